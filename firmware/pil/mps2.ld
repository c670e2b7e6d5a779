/* QEMU mps2-an386 (Cortex-M4): code at 0 (4 MB), RAM at 0x20000000 (4 MB). .data is linked
   straight into RAM: QEMU's ELF loader writes it (a real part would copy it at start-up).
   The symbols newlib's rdimon start-up needs: __bss_start__, __bss_end__, end, __end__,
   __heap_limit, __stack; the init/fini arrays of __libc_init_array. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *(.text*)
        KEEP(*(.init))
        KEEP(*(.fini))
        *(.rodata*)
        . = ALIGN(4);
    } > FLASH

    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    .init_array :
    {
        __preinit_array_start = .;
        KEEP(*(.preinit_array*))
        __preinit_array_end = .;
        __init_array_start = .;
        KEEP(*(SORT(.init_array.*)))
        KEEP(*(.init_array*))
        __init_array_end = .;
        __fini_array_start = .;
        KEEP(*(SORT(.fini_array.*)))
        KEEP(*(.fini_array*))
        __fini_array_end = .;
    } > FLASH

    .data : { *(.data*) . = ALIGN(4); } > RAM

    .bss (NOLOAD) :
    {
        __bss_start__ = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end__ = .;
    } > RAM

    end = .;
    __end__ = .;
    __heap_limit = ORIGIN(RAM) + LENGTH(RAM) - 0x10000;
    __stack = ORIGIN(RAM) + LENGTH(RAM);
}
