/* invpend_hal.h: the hardware the reference firmware needs, one function each. A board's binding implements them
 * (host/hal_host.c for the host build and its tests, arduino/invpend_rig.ino, stm32/hal_stm32.c) and calls
 * invpend_rig_tick() from a timer at the control period and invpend_rig_poll() from its main loop.
 *
 * Units and signs are the rig file's: the cart's count grows towards +x, the pole's towards +theta (the top of the
 * pole leaning towards +x); the motor's command is in the rig's unit (PWM duty in [-1, 1], or volts), > 0 pushing
 * the cart towards +x.
 */
#ifndef INVPEND_HAL_H
#define INVPEND_HAL_H

#include <stdint.h>

#define INVPEND_SWITCH_END_LOW 0x01u  /* the end switch at the rail's -x end is pressed */
#define INVPEND_SWITCH_END_HIGH 0x02u /* ... at its +x end */
#define INVPEND_SWITCH_FAULT 0x04u    /* the motor driver's fault line, or the emergency stop */

/* Latch both encoders' counts (quadrature, counted on both edges of both channels) and the switches, now. */
void hal_read(int32_t *cart_count, int32_t *pole_count, uint8_t *switches);

/* Drive the motor with `command` (the rig's unit, already clipped to its limit) if `enable`, else brake it to zero
 * and disable the driver. An H-bridge: the sign to the direction pin, |command| to the PWM's duty. */
void hal_motor(float command, int enable);

/* Microseconds since power-up, wrapping at 2^32. */
uint32_t hal_micros(void);

/* The link to the PC: the bytes received since the last call, at most `max` (never blocks), and bytes to send. */
int hal_link_read(uint8_t *buffer, int max);
void hal_link_write(const uint8_t *bytes, int count);

#endif /* INVPEND_HAL_H */
