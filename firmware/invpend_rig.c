/* invpend_rig.c: the reference firmware's core, plain C99 over invpend_hal.h (see invpend_rig.h). */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "invpend_hal.h"
#include "invpend_rig.h"

#ifndef INVPEND_CONTROLLER_HEADER
#define INVPEND_CONTROLLER_HEADER "controller.h"
#endif
#include INVPEND_CONTROLLER_HEADER

#define PROTOCOL_VERSION 1u
#define KIND_HELLO_REQUEST 0x01u
#define KIND_SAMPLE 0x02u
#define KIND_COMMAND 0x03u
#define KIND_HEARTBEAT 0x04u
#define KIND_HELLO 0x81u
#define KIND_READING 0x82u
#define FLAG_END_LOW 0x01u
#define FLAG_END_HIGH 0x02u
#define FLAG_FAULT 0x04u
#define FLAG_ENABLED 0x08u
#define FLAG_WATCHDOG 0x10u
#define MAX_FRAME 64
/* 2.5 control periods without a command, in microseconds: two periods, and half of one for the link's jitter */
#define WATCHDOG_US ((uint32_t)(2.5f * INVPEND_PERIOD_S * 1e6f))

static volatile int mode = INVPEND_MODE_PC;
static volatile int enabled = 0;       /* the motor enabled (PC mode: by the PC; on-board: armed) */
static volatile float command = 0.0f;  /* PC mode: the PC's last command, held */
static volatile uint32_t last_command_us = 0;
static volatile uint8_t latched = 0;   /* the watchdog's flag, until a command enables again */
static invpend_t controller;           /* on-board mode's exported controller */
static uint8_t inbox[MAX_FRAME];
static int inbox_used = 0;

/* -- the wire: CRC-16/CCITT-FALSE, COBS, little-endian fields ------------------------------------------------- */

static uint16_t crc16(const uint8_t *data, int n)
{
    uint16_t crc = 0xFFFFu;
    int i, bit;
    for (i = 0; i < n; ++i) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (bit = 0; bit < 8; ++bit)
            crc = (uint16_t)((crc & 0x8000u) ? (uint16_t)(crc << 1) ^ 0x1021u : (uint16_t)(crc << 1));
    }
    return crc;
}

static int cobs_encode(const uint8_t *in, int n, uint8_t *out)
{
    int read = 0, write = 1, code_at = 0;
    uint8_t code = 1;
    while (read < n) {
        if (in[read] == 0) {
            out[code_at] = code;
            code = 1;
            code_at = write++;
        } else {
            out[write++] = in[read];
            if (++code == 0xFF) {
                out[code_at] = code;
                code = 1;
                code_at = write++;
            }
        }
        ++read;
    }
    out[code_at] = code;
    return write;
}

static int cobs_decode(const uint8_t *in, int n, uint8_t *out)
{
    int read = 0, write = 0, i;
    while (read < n) {
        uint8_t code = in[read];
        if (code == 0 || read + code > n) return -1;
        ++read;
        for (i = 1; i < code; ++i) out[write++] = in[read++];
        if (code != 0xFF && read < n) out[write++] = 0;
    }
    return write;
}

static void put_u16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static void put_u32(uint8_t *p, uint32_t v) { put_u16(p, (uint16_t)v); put_u16(p + 2, (uint16_t)(v >> 16)); }
static void put_f32(uint8_t *p, float f) { uint32_t v; memcpy(&v, &f, 4); put_u32(p, v); }
static uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static float get_f32(const uint8_t *p)
{
    uint32_t v = (uint32_t)get_u16(p) | ((uint32_t)get_u16(p + 2) << 16);
    float f;
    memcpy(&f, &v, 4);
    return f;
}

static void send_frame(uint8_t kind, uint16_t seq, const uint8_t *payload, int n)
{
    uint8_t raw[MAX_FRAME], wire[MAX_FRAME + 2];
    int size;
    raw[0] = kind;
    put_u16(raw + 1, seq);
    memcpy(raw + 3, payload, (size_t)n);
    put_u16(raw + 3 + n, crc16(raw, 3 + n));
    size = cobs_encode(raw, 5 + n, wire);
    wire[size++] = 0;
    hal_link_write(wire, size);
}

/* -- the rig ---------------------------------------------------------------------------------------------------- */

static void motor_off(void)
{
    enabled = 0;
    command = 0.0f;
    hal_motor(0.0f, 0);
}

static uint8_t flags_of(uint8_t switches)
{
    uint8_t flags = 0;
    if (switches & INVPEND_SWITCH_END_LOW) flags |= FLAG_END_LOW;
    if (switches & INVPEND_SWITCH_END_HIGH) flags |= FLAG_END_HIGH;
    if (switches & INVPEND_SWITCH_FAULT) flags |= FLAG_FAULT;
    if (enabled) flags |= FLAG_ENABLED;
    return (uint8_t)(flags | latched);
}

static void send_hello(uint16_t seq)
{
    uint8_t p[23];
    p[0] = PROTOCOL_VERSION;
    put_u32(p + 1, (uint32_t)(INVPEND_PERIOD_S * 1e6f + 0.5f));
    put_f32(p + 5, INVPEND_X_COUNTS_PER_M);
    put_f32(p + 9, INVPEND_THETA_COUNTS_PER_REV);
    put_f32(p + 13, INVPEND_THETA_AT_ZERO);
    p[17] = INVPEND_COMMAND_UNIT_CODE;
    put_f32(p + 18, INVPEND_COMMAND_LIMIT);
    p[22] = (uint8_t)mode;
    send_frame(KIND_HELLO, seq, p, 23);
}

static void send_reading(uint16_t seq)
{
    int32_t x, theta;
    uint8_t switches, p[13];
    hal_read(&x, &theta, &switches);
    put_u32(p, hal_micros());
    put_u32(p + 4, (uint32_t)x);
    put_u32(p + 8, (uint32_t)theta);
    p[12] = flags_of(switches);
    send_frame(KIND_READING, seq, p, 13);
}

static void on_command(const uint8_t *p)
{
    float value = get_f32(p);
    int enable = p[4] != 0;
    last_command_us = hal_micros();
    if (!enable) {
        motor_off();
        return;
    }
    latched = 0;
    if (mode == INVPEND_MODE_ONBOARD) {
        if (!enabled) invpend_init(&controller); /* armed: the controller starts afresh */
        enabled = 1;
        return;
    }
    if (!(value == value)) value = 0.0f; /* a NaN commands nothing */
    command = fminf(fmaxf(value, -INVPEND_COMMAND_LIMIT), INVPEND_COMMAND_LIMIT);
    enabled = 1;
    hal_motor(command, 1);
}

static void on_frame(const uint8_t *raw, int n)
{
    uint8_t kind;
    uint16_t seq;
    if (n < 5 || crc16(raw, n - 2) != get_u16(raw + n - 2)) return;
    kind = raw[0];
    seq = get_u16(raw + 1);
    n -= 5; /* the payload's length */
    if (kind == KIND_HELLO_REQUEST && n == 1) {
        motor_off(); /* every session starts disabled */
        latched = 0;
        send_hello(seq);
    } else if (kind == KIND_SAMPLE && n == 0) {
        send_reading(seq);
    } else if (kind == KIND_COMMAND && n == 5) {
        on_command(raw + 3);
    } else if (kind == KIND_HEARTBEAT && n == 0) {
        send_frame(KIND_HEARTBEAT, seq, raw, 0);
    }
}

void invpend_rig_init(int which)
{
    mode = which;
    inbox_used = 0;
    latched = 0;
    invpend_init(&controller);
    motor_off();
}

void invpend_rig_poll(void)
{
    uint8_t bytes[MAX_FRAME], raw[MAX_FRAME];
    int n = hal_link_read(bytes, MAX_FRAME), i;
    for (i = 0; i < n; ++i) {
        if (bytes[i] != 0) {
            if (inbox_used < MAX_FRAME) inbox[inbox_used++] = bytes[i];
            else inbox_used = MAX_FRAME + 1; /* too long: noise, dropped at the next zero */
            continue;
        }
        if (inbox_used > 0 && inbox_used <= MAX_FRAME) {
            int size = cobs_decode(inbox, inbox_used, raw);
            if (size > 0) on_frame(raw, size);
        }
        inbox_used = 0;
    }
}

void invpend_rig_tick(void)
{
    int32_t x, theta;
    uint8_t switches;
    hal_read(&x, &theta, &switches);
    if (switches & (INVPEND_SWITCH_END_LOW | INVPEND_SWITCH_END_HIGH | INVPEND_SWITCH_FAULT)) {
        if (enabled) motor_off(); /* the board's own cut-off: whatever the PC or the controller says */
        return;
    }
    if (mode == INVPEND_MODE_PC) {
        if (enabled && (uint32_t)(hal_micros() - last_command_us) > WATCHDOG_US) {
            motor_off();
            latched = FLAG_WATCHDOG;
        }
        return;
    }
    if (enabled) {
        float u = invpend_step(&controller, (float)x / INVPEND_X_COUNTS_PER_M,
                               INVPEND_THETA_AT_ZERO + 6.28318531f * (float)theta / INVPEND_THETA_COUNTS_PER_REV);
        if (invpend_fault(&controller) != INVPEND_FAULT_NONE) {
            motor_off();
            return;
        }
        hal_motor(u, 1);
    }
}

int invpend_rig_enabled(void)
{
    return enabled;
}
