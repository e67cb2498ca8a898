/*
 * main.c - processor-in-the-loop target: the RFPT controller behind the CMSDK UART of QEMU's
 * mps2-an500 board (Cortex-M7), answering each frame of the rfpt_link protocol
 * (docs/protocol.md).  No semihosting on the link: the host talks to UART0 through QEMU's
 * -serial (a TCP socket on 127.0.0.1).  Built by `rfpt pil` with the scenario's rfpt_config.h
 * and the start-up code and linker script of firmware/target/.
 *
 * The three functions a board supplies to rfpt_link are here: read byte and write byte on
 * UART0, and the cycle counter (SysTick, 24 bits, on the 25 MHz processor clock; a real
 * Cortex-M7 would use DWT->CYCCNT).
 *
 * The controller is the one of rfpt.h for the header's joints: one axis, or a robot scenario's
 * n joints (the closed-form arm model built in), one rfpt_step_n for all joints a cycle, built
 * with the limits the header names (RFPT_CONFIG_CFLAGS).
 */
#include <stdint.h>

#include "rfpt_config.h"
#include "rfpt.h"
#include "rfpt_link.h"

#define PIL_CLOCK_HZ 25000000u /* mps2-an500 system clock */

/* CMSDK APB UART0 */
#define UART0_BASE 0x40004000u
#define UART_DATA (*(volatile uint32_t *)(UART0_BASE + 0x00u))
#define UART_STATE (*(volatile uint32_t *)(UART0_BASE + 0x04u))
#define UART_CTRL (*(volatile uint32_t *)(UART0_BASE + 0x08u))
#define UART_INTCLEAR (*(volatile uint32_t *)(UART0_BASE + 0x0Cu))
#define UART_BAUDDIV (*(volatile uint32_t *)(UART0_BASE + 0x10u))
#define UART_STATE_TXFULL 0x1u
#define UART_STATE_RXFULL 0x2u
#define UART_CTRL_TXEN 0x1u
#define UART_CTRL_RXEN 0x2u
#define UART_CTRL_RXINTEN 0x8u
#define UART_INT_RX 0x2u
#define UART0_RX_IRQ 0u /* NVIC line of UART0's receive interrupt on mps2-an500 */

/* NVIC */
#define NVIC_ISER0 (*(volatile uint32_t *)0xE000E100u)
#define NVIC_ICPR0 (*(volatile uint32_t *)0xE000E280u)

/* SysTick */
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static rfpt_link_t link;

static const rfpt_params_t params = RFPT_CONFIG_INIT;

static int uart_read(void *ctx)
{
    (void)ctx;
    if (!(UART_STATE & UART_STATE_RXFULL))
        return -1;
    return (int)(UART_DATA & 0xFFu);
}

static void uart_write(void *ctx, uint8_t b)
{
    (void)ctx;
    while (UART_STATE & UART_STATE_TXFULL) {
    }
    UART_DATA = b;
}

static uint32_t systick_cycles(void *ctx)
{
    (void)ctx;
    return 0xFFFFFFu - (SYST_CVR & 0xFFFFFFu); /* counts up */
}

int main(void)
{
    rfpt_link_io_t io;
    UART_BAUDDIV = 16u; /* the smallest divider the UART accepts */
    /* Sleep while no byte comes (WFI) instead of spinning: the receive interrupt only wakes the
     * core, it is never taken (PRIMASK stays set, so no handler is needed), and a byte that
     * arrives between the last poll and the WFI leaves it pending, so WFI returns at once. */
    __asm volatile("cpsid i" ::: "memory");
    UART_CTRL = UART_CTRL_TXEN | UART_CTRL_RXEN | UART_CTRL_RXINTEN;
    NVIC_ISER0 = 1u << UART0_RX_IRQ;
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 0x5u; /* enable, processor clock, no interrupt */
    io.read_byte = uart_read;
    io.write_byte = uart_write;
    io.read_cycles = systick_cycles;
    io.cycle_mask = 0xFFFFFFu;
    io.clock_hz = PIL_CLOCK_HZ;
    io.ctx = 0;
    if (rfpt_link_init(&link, &params, RFPT_CONFIG_N_JOINTS, RFPT_CONFIG_FINGERPRINT, &io) != 0)
        return 1;
    for (;;) {
        (void)rfpt_link_poll(&link);
        UART_INTCLEAR = UART_INT_RX;
        NVIC_ICPR0 = 1u << UART0_RX_IRQ;
        if (!(UART_STATE & UART_STATE_RXFULL))
            __asm volatile("wfi" ::: "memory");
    }
}
