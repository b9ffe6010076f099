// The little of the Arduino core that gripper.ino uses, on the host, for the differential test
// in test_gripper_firmware.py: a simulated clock, ADC and serial port driven by harness.cpp.
#pragma once
#include <stdint.h>
#include <stdio.h>
#include <string.h>

extern unsigned long sim_millis;
extern int sim_adc;

inline unsigned long millis() { return sim_millis; }
inline void delay(unsigned long ms) { sim_millis += ms; }
inline int analogRead(uint8_t) { return sim_adc; }
inline void noInterrupts() {}
inline void interrupts() {}
static const uint8_t A0 = 14;

class SimSerial {
 public:
  void begin(unsigned long baud) { this->baud = baud; }
  int available() { return rx_len - rx_pos; }
  int read() { return rx_pos < rx_len ? rx[rx_pos++] : -1; }
  size_t write(const uint8_t *data, size_t n) {
    printf("tx ");
    for (size_t i = 0; i < n; i++) printf("%02x", data[i]);
    printf("\n");
    return n;
  }
  void feed(const uint8_t *data, int n) {
    rx_len = rx_pos = 0;
    memcpy(rx, data, n);
    rx_len = n;
  }
  unsigned long baud = 0;

 private:
  uint8_t rx[512];
  int rx_len = 0, rx_pos = 0;
};
extern SimSerial Serial;
