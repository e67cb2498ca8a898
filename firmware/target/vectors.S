/* vectors.S - the golden vectors (vectors.bin, little-endian float64) as a constant array. */
    .section .rodata.golden, "a"
    .balign 8
    .global golden_vectors
golden_vectors:
    .incbin VECTORS_BIN
    .global golden_vectors_end
golden_vectors_end:
