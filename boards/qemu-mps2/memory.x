/* mps2-an386 (Cortex-M4F) and mps2-an500 (Cortex-M7) under QEMU share this map:
   ZBT SSRAM1 (4 MiB at 0x00000000) holds code and the fixture, ZBT SSRAM2&3
   (4 MiB at 0x20000000) holds data; both checked with QEMU's `info mtree`. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
