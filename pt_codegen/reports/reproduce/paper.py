"""The paper's reported numbers that the reproduction is set beside (all from the seed text).

Section 4.1: maximum disturbance estimation error, and the "17.9 %" that follows from it.
Section 4.2: Table 2 (MPTE [um], IAE, ITAE) and the maximum position estimation errors
|x1 - xhat1| [um] stated in the text.  Figure 9 (peak and RMS of u) has no numbers in the
text, only the statement that "our method yields the lowest peak and RMS values".
"""
from __future__ import annotations

OURS = "pteso_ptsmc"
SPTESO = "spteso_ptnsmc"
FTESO = "fteso_csmc"

LABELS = {
    OURS: "PTESO-PTSMC (proposed)",
    SPTESO: "SPTESO-PTNSMC",
    FTESO: "FTESO-CSMC",
}

#: Section 4.1: "The maximum disturbance estimation errors for the two methods are 1.62e4 and
#: 1.33e4, respectively, with PTESO achieving 17.9% higher accuracy than SPTESO."
SECTION_41_MAX_DTILDE = {SPTESO: 1.62e4, OURS: 1.33e4}
SECTION_41_IMPROVEMENT = 0.179

#: Table 2.
TABLE_2 = {
    "sine5": {
        FTESO: {"mpte": 0.266, "iae": 0.114, "itae": 0.019},
        SPTESO: {"mpte": 0.412, "iae": 0.151, "itae": 0.023},
        OURS: {"mpte": 0.122, "iae": 0.052, "itae": 0.009},
    },
    "sine20": {
        FTESO: {"mpte": 2.547, "iae": 0.749, "itae": 0.174},
        SPTESO: {"mpte": 3.438, "iae": 1.021, "itae": 0.249},
        OURS: {"mpte": 0.694, "iae": 0.298, "itae": 0.047},
    },
    "composite": {
        FTESO: {"mpte": 0.891, "iae": 0.193, "itae": 0.099},
        SPTESO: {"mpte": 1.348, "iae": 0.266, "itae": 0.132},
        OURS: {"mpte": 0.443, "iae": 0.129, "itae": 0.061},
    },
}

#: Maximum position estimation errors |x1 - xhat1| [um] from the text of section 4.2.  For the
#: composite signal the text gives 0.083 for the PTESO and improvements of 79.5 % (FTESO) and
#: 59.1 % (SPTESO); the two baseline values here are derived from those percentages.
ESTIMATION_ERROR = {
    "sine5": {FTESO: 0.22, SPTESO: 0.15, OURS: 0.08},
    "sine20": {FTESO: 0.49, SPTESO: 0.78, OURS: 0.15},
    "composite": {FTESO: round(0.083 / (1 - 0.795), 3), SPTESO: round(0.083 / (1 - 0.591), 3), OURS: 0.083},
}
ESTIMATION_ERROR_DERIVED = {("composite", FTESO), ("composite", SPTESO)}

#: The paper's ordering in Table 2: best first.
TABLE_2_ORDER = (OURS, FTESO, SPTESO)
