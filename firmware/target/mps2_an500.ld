/* Minimal memory map of QEMU's mps2-an500 board (Cortex-M7): code/constants in ZBT SSRAM1 at
 * 0x00000000 (used as flash), data, bss and stack in SSRAM2/3 at 0x20000000. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 2M
}

ENTRY(Reset_Handler)
_stack_size = 16K;

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        . = ALIGN(8);
    } > FLASH

    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    _sidata = LOADADDR(.data);
    .data :
    {
        . = ALIGN(8);
        _sdata = .;
        *(.data*)
        . = ALIGN(8);
        _edata = .;
    } > RAM AT > FLASH

    .bss (NOLOAD) :
    {
        . = ALIGN(8);
        _sbss = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(8);
        _ebss = .;
    } > RAM

    . = ALIGN(8);
    end = .;            /* newlib's heap start: the controller never uses a heap */
    _stack_limit = ORIGIN(RAM) + LENGTH(RAM) - _stack_size;
    _estack = ORIGIN(RAM) + LENGTH(RAM);
}
