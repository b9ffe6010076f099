// Host stand-in for the Arduino Servo library: remembers the pulse width it was given.
#pragma once
#include <stdint.h>

class Servo {
 public:
  uint8_t attach(int pin, int min_us, int max_us) {
    this->pin = pin;
    this->min_us = min_us;
    this->max_us = max_us;
    return 0;
  }
  void writeMicroseconds(int us) { this->us = us < min_us ? min_us : (us > max_us ? max_us : us); }
  int pin = -1, min_us = 544, max_us = 2400, us = 1500;
};
