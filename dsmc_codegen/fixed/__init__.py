"""Stage two: number formats, the integer-only twins of the C runtime's primitives, the
one rounding rule and coefficient quantiser, and the physical-to-word conversion."""
