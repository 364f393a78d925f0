/* hal_stm32.c: the reference firmware on an STM32 with ST's HAL (a thin example for a CubeMX project;
 * docs/firmware.md). Tested targets: none here (no hardware in CI); written for an STM32F4/G4 Nucleo:
 *
 *   TIM2 (32-bit) and TIM3 in encoder mode (TI1 and TI2, x4) on the cart's and the pole's encoder;
 *   TIM1 channel 1 as the H-bridge's PWM (its ARR the full duty), a GPIO for its direction;
 *   TIM6 interrupting at the control period (its prescaler and ARR from INVPEND_PERIOD_S);
 *   USART2 (the ST-LINK's virtual COM port) at 921,600 baud, received byte by byte into a ring by interrupt;
 *   the two end switches and the driver's fault line as inputs pulled up, active low.
 *
 * Copy invpend_hal.h, invpend_rig.h, invpend_rig.c and the exported controller.c/.h into the project, call
 * hal_stm32_start() after CubeMX's initialisation and invpend_rig_poll() in the main loop.
 */
#include "main.h" /* CubeMX: the handles and pin names below */

#include "controller.h"
#include "invpend_hal.h"
#include "invpend_rig.h"

extern TIM_HandleTypeDef htim1, htim2, htim3, htim6;
extern UART_HandleTypeDef huart2;

#define RING 256u
static volatile uint8_t ring[RING];
static volatile uint32_t ring_in = 0, ring_out = 0;
static uint8_t rx_byte;

void hal_read(int32_t *cart_count, int32_t *pole_count, uint8_t *switches)
{
    *cart_count = (int32_t)__HAL_TIM_GET_COUNTER(&htim2);
    *pole_count = (int16_t)__HAL_TIM_GET_COUNTER(&htim3); /* a 16-bit counter: a pole within +-8 turns of zero */
    *switches = (HAL_GPIO_ReadPin(END_LOW_GPIO_Port, END_LOW_Pin) == GPIO_PIN_RESET ? INVPEND_SWITCH_END_LOW : 0)
              | (HAL_GPIO_ReadPin(END_HIGH_GPIO_Port, END_HIGH_Pin) == GPIO_PIN_RESET ? INVPEND_SWITCH_END_HIGH : 0)
              | (HAL_GPIO_ReadPin(FAULT_GPIO_Port, FAULT_Pin) == GPIO_PIN_RESET ? INVPEND_SWITCH_FAULT : 0);
}

void hal_motor(float command, int enable)
{
    float duty = enable ? command : 0.0f; /* a duty in [-1, 1]; a rig in volts: divide by the supply's volts */
    uint32_t full = __HAL_TIM_GET_AUTORELOAD(&htim1);
    HAL_GPIO_WritePin(DIR_GPIO_Port, DIR_Pin, duty >= 0.0f ? GPIO_PIN_SET : GPIO_PIN_RESET);
    __HAL_TIM_SET_COMPARE(&htim1, TIM_CHANNEL_1, (uint32_t)((duty >= 0.0f ? duty : -duty) * (float)full));
}

uint32_t hal_micros(void)
{
    return HAL_GetTick() * 1000u + (uint32_t)(1000u - (SysTick->VAL * 1000u) / (SysTick->LOAD + 1u));
}

int hal_link_read(uint8_t *buffer, int max)
{
    int n = 0;
    while (n < max && ring_out != ring_in) buffer[n++] = ring[ring_out++ % RING];
    return n;
}

void hal_link_write(const uint8_t *bytes, int count)
{
    HAL_UART_Transmit(&huart2, (uint8_t *)bytes, (uint16_t)count, 2);
}

void HAL_UART_RxCpltCallback(UART_HandleTypeDef *huart)
{
    if (huart == &huart2) {
        ring[ring_in++ % RING] = rx_byte;
        HAL_UART_Receive_IT(&huart2, &rx_byte, 1);
    }
}

void HAL_TIM_PeriodElapsedCallback(TIM_HandleTypeDef *htim)
{
    if (htim == &htim6) invpend_rig_tick();
}

void hal_stm32_start(int mode)
{
    HAL_TIM_Encoder_Start(&htim2, TIM_CHANNEL_ALL);
    HAL_TIM_Encoder_Start(&htim3, TIM_CHANNEL_ALL);
    HAL_TIM_PWM_Start(&htim1, TIM_CHANNEL_1);
    HAL_UART_Receive_IT(&huart2, &rx_byte, 1);
    invpend_rig_init(mode);
    HAL_TIM_Base_Start_IT(&htim6);
}
