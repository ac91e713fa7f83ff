/* RV32 PIL link script for QEMU virt: 1 MiB of the DRAM at 0x80000000. */
MEMORY { RAM (rwx) : ORIGIN = 0x80000000, LENGTH = 1M }
ENTRY(_start)
_estack = ORIGIN(RAM) + LENGTH(RAM);
SECTIONS
{
  .text : { *(.text.start) *(.text .text.*) } > RAM
  .rodata : { *(.rodata .rodata.*) *(.srodata .srodata.*) } > RAM
  .data : { *(.data .data.*) *(.sdata .sdata.*) } > RAM
  .bss : {
    . = ALIGN(4);
    _sbss = .;
    *(.sbss .sbss.*) *(.bss .bss.*) *(COMMON)
    . = ALIGN(4);
    _ebss = .;
  } > RAM
}
