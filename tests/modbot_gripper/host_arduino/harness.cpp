// Runs gripper.ino on the host. Reads commands from stdin, one per line:
//   boot          call setup()
//   adc N         analogRead() returns N from now on
//   rx HEX        these bytes arrive; loop() runs once at the present time
//   run MS        advance the clock MS milliseconds, calling loop() every millisecond
//   servo         print "servo <pulse us>"
// Replies are printed as "tx HEX" lines when the sketch writes them.
#include "Arduino.h"

unsigned long sim_millis = 0;
int sim_adc = 512;
SimSerial Serial;

#include GRIPPER_INO

int main() {
  char line[1200];
  while (fgets(line, sizeof line, stdin)) {
    char cmd[16] = {0};
    if (sscanf(line, "%15s", cmd) != 1) continue;
    if (!strcmp(cmd, "boot")) {
      setup();
    } else if (!strcmp(cmd, "adc")) {
      sscanf(line + 3, "%d", &sim_adc);
    } else if (!strcmp(cmd, "rx")) {
      uint8_t buf[512];
      int n = 0;
      unsigned v;
      const char *p = line + 2;
      while (*p == ' ') p++;
      while (n < 512 && sscanf(p, "%2x", &v) == 1) { buf[n++] = (uint8_t)v; p += 2; }
      Serial.feed(buf, n);
      loop();
    } else if (!strcmp(cmd, "run")) {
      long ms = 0;
      sscanf(line + 3, "%ld", &ms);
      for (long i = 0; i < ms; i++) { sim_millis++; loop(); }
    } else if (!strcmp(cmd, "servo")) {
      printf("servo %d\n", servo.us);
    }
    fflush(stdout);
  }
  return 0;
}
