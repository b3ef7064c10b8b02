"""Kernel coefficients of the elementary functions, exact hex: written by
``python -m pt_codegen.lowering.elementary.fit`` (mpmath.chebyfit at 60 digits, rounded once to the
format); do not edit."""

COEFFICIENTS = {
    'single': {
        'exp': ('0x1.6d16060000000p-10', '0x1.12106c0000000p-7', '0x1.5555160000000p-5', '0x1.5554d80000000p-3', '0x1.0000000000000p-1'),  # max |g - fit| = 6.83e-08
        'cos': ('0x1.9bacd60000000p-16', '-0x1.6c12800000000p-10', '0x1.5555540000000p-5'),  # max |g - fit| = 2.26e-09
        'sin': ('0x1.6d939a0000000p-19', '-0x1.a013220000000p-13', '0x1.11110e0000000p-7', '-0x1.5555560000000p-3'),  # max |g - fit| = 3.29e-11
        'tanh': ('0x1.44e9f00000000p-9', '-0x1.164c5a0000000p-7', '0x1.65573a0000000p-6', '-0x1.ba12840000000p-5', '0x1.1111020000000p-3', '-0x1.5555560000000p-2'),  # max |g - fit| = 5.18e-10
    },
    'double': {
        'exp': ('0x1.1f75aba0b1e2ep-29', '0x1.af52906239de4p-26', '0x1.27e4da1a3bf04p-22', '0x1.71ddffef9e7b1p-19', '0x1.a01a01a741b3cp-16', '0x1.a01a01aca0134p-13', '0x1.6c16c16c16212p-10', '0x1.111111110ff87p-7', '0x1.5555555555556p-5', '0x1.5555555555557p-3', '0x1.0000000000000p-1'),  # max |g - fit| = 1.56e-18
        'cos': ('-0x1.905db35e3086ap-37', '0x1.1eeb3bafbb15dp-29', '-0x1.27e4f9eb9238ep-22', '0x1.a01a019f2bd7bp-16', '-0x1.6c16c16c168d0p-10', '0x1.5555555555555p-5'),  # max |g - fit| = 1.62e-18
        'sin': ('-0x1.aaf4c3626bdd9p-41', '0x1.6121425bdd148p-33', '-0x1.ae6453c4a3e65p-26', '0x1.71de3a5432adep-19', '-0x1.a01a01a0197b6p-13', '0x1.1111111111110p-7', '-0x1.5555555555555p-3'),  # max |g - fit| = 1.53e-20
        'tanh': ('-0x1.4dd64c4408d7dp-16', '0x1.609e5c35f9bb6p-14', '-0x1.eab18a5c50b59p-13', '0x1.34a742ffcbcdfp-11', '-0x1.7d94a3d109fa1p-10', '0x1.d6d304efb7a5fp-9', '-0x1.226e31eaee69dp-7', '0x1.664f48713f32bp-6', '-0x1.ba1ba1b9edf51p-5', '0x1.1111111110f9cp-3', '-0x1.5555555555555p-2'),  # max |g - fit| = 1.36e-17
    },
}
