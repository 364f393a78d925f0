/* invpend_rig.h: the reference firmware of a cart-pole rig for invpend (docs/firmware.md).
 *
 * It speaks the rig's side of invpend's link protocol (docs/protocol.md) and runs in one of two modes:
 *   INVPEND_MODE_PC       the PC runs the controller (invpend run): the board answers SAMPLE with a READING of its
 *                         encoders and applies each COMMAND; a watchdog zeroes the motor when no command comes for
 *                         2.5 control periods;
 *   INVPEND_MODE_ONBOARD  the exported controller (invpend export --controller NAME --rig RIG.toml --format c) runs
 *                         in the timer's interrupt; a COMMAND with enable = 1 arms it, enable = 0 disarms it; the PC
 *                         may still ask for READINGs.
 * In both, an end switch or the fault line zeroes the motor at once, whatever the PC says.
 *
 * Its numbers (the period, the encoders, the command's unit and limit) come from the exported controller's header,
 * made from the rig file, so that the board's hello agrees with the rig file that invpend run checks it against.
 */
#ifndef INVPEND_RIG_H
#define INVPEND_RIG_H

#define INVPEND_MODE_PC 0
#define INVPEND_MODE_ONBOARD 1

void invpend_rig_init(int mode);
void invpend_rig_tick(void);  /* from the timer, every INVPEND_PERIOD_S */
void invpend_rig_poll(void);  /* from the main loop, as often as it turns */
int invpend_rig_enabled(void); /* the motor is enabled now */

#endif /* INVPEND_RIG_H */
