/* invpend_rig.ino: the reference firmware on an Arduino-style board (a thin example; docs/firmware.md).
 *
 * Copy into this sketch's folder: ../../invpend_hal.h, ../../invpend_rig.h, ../../invpend_rig.c, and the
 * controller.c and controller.h that `invpend export --controller NAME --rig RIG.toml --format c --out controller.c`
 * wrote for your rig. Then set the pins below and MODE, build and flash.
 *
 * Wiring: two quadrature encoders on interrupt-capable pins (A and B of each), an H-bridge's PWM and direction
 * inputs, the two end switches and the driver's fault line to ground (the inputs pulled up). The link is the
 * board's USB serial at 921,600 baud: `invpend run --link serial:/dev/ttyACM0@921600`.
 * Counting in software on pin interrupts keeps up with a few tens of kHz of edges; a faster encoder needs the
 * board's hardware quadrature counters (the STM32 binding uses them).
 */
extern "C" {
#include "invpend_hal.h"
#include "invpend_rig.h"
#include "controller.h"
}

#define MODE INVPEND_MODE_PC /* or INVPEND_MODE_ONBOARD: the exported controller runs on the board */
static const uint8_t CART_A = 2, CART_B = 3, POLE_A = 18, POLE_B = 19;
static const uint8_t PWM = 9, DIR = 8, END_LOW = 4, END_HIGH = 5, FAULT = 6;

static volatile int32_t cart = 0, pole = 0;
static const int8_t STEP[16] = {0, 1, -1, 0, -1, 0, 0, 1, 1, 0, 0, -1, 0, -1, 1, 0}; /* x4 quadrature */
static volatile uint8_t cart_ab = 0, pole_ab = 0;

static void on_cart(void)
{
    cart_ab = (uint8_t)(((cart_ab << 2) | (digitalRead(CART_A) << 1) | digitalRead(CART_B)) & 0x0F);
    cart += STEP[cart_ab];
}

static void on_pole(void)
{
    pole_ab = (uint8_t)(((pole_ab << 2) | (digitalRead(POLE_A) << 1) | digitalRead(POLE_B)) & 0x0F);
    pole += STEP[pole_ab];
}

extern "C" void hal_read(int32_t *cart_count, int32_t *pole_count, uint8_t *switches)
{
    noInterrupts();
    *cart_count = cart;
    *pole_count = pole;
    interrupts();
    *switches = (digitalRead(END_LOW) == LOW ? INVPEND_SWITCH_END_LOW : 0)
              | (digitalRead(END_HIGH) == LOW ? INVPEND_SWITCH_END_HIGH : 0)
              | (digitalRead(FAULT) == LOW ? INVPEND_SWITCH_FAULT : 0);
}

extern "C" void hal_motor(float command, int enable)
{
    /* a duty in [-1, 1] (a rig commanded in volts: divide by the supply's volts here) */
    float duty = enable ? command : 0.0f;
    digitalWrite(DIR, duty >= 0.0f ? HIGH : LOW);
    analogWrite(PWM, (int)(fabsf(duty) * 255.0f + 0.5f));
}

extern "C" uint32_t hal_micros(void) { return micros(); }
extern "C" int hal_link_read(uint8_t *buffer, int max)
{
    int n = 0;
    while (n < max && Serial.available() > 0) buffer[n++] = (uint8_t)Serial.read();
    return n;
}
extern "C" void hal_link_write(const uint8_t *bytes, int count) { Serial.write(bytes, count); }

static uint32_t deadline;

void setup()
{
    pinMode(PWM, OUTPUT);
    pinMode(DIR, OUTPUT);
    pinMode(END_LOW, INPUT_PULLUP);
    pinMode(END_HIGH, INPUT_PULLUP);
    pinMode(FAULT, INPUT_PULLUP);
    attachInterrupt(digitalPinToInterrupt(CART_A), on_cart, CHANGE);
    attachInterrupt(digitalPinToInterrupt(CART_B), on_cart, CHANGE);
    attachInterrupt(digitalPinToInterrupt(POLE_A), on_pole, CHANGE);
    attachInterrupt(digitalPinToInterrupt(POLE_B), on_pole, CHANGE);
    Serial.begin(921600);
    invpend_rig_init(MODE);
    deadline = micros();
}

void loop()
{
    /* the period on an absolute deadline from micros(); a hardware timer's interrupt does it tighter */
    if ((int32_t)(micros() - deadline) >= 0) {
        deadline += (uint32_t)(INVPEND_PERIOD_S * 1e6f);
        invpend_rig_tick();
    }
    invpend_rig_poll();
}
