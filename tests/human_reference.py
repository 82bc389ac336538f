"""Reference data shared by the tests, typed independently of the package."""

import numpy as np

CENTERS = np.round(0.5 + 0.2 * np.arange(38), 9)  # 0.5 ... 7.9 Hz, typed independently of band_centers

# The comparison with the human curve as the paper makes it (config ``comparison``): the low (1.2-2.6 Hz) and
# high (3-8 Hz) windows, differences taken as simulated minus human, t-based 95 % confidence intervals
COMPARISON = {
    "low_window": [1.2, 2.6],
    "high_window": [3.0, 8.0],
    "sign": "sim_minus_human",
    "ci_method": "t",
    "confidence": 0.95,
}

# Human IP/CoM medians per band, 0.5 ... 7.9 Hz (Boehm et al. 2019, as used by the paper)
HUMAN = np.array(
    [
        2.355,
        1.7913,
        1.4936,
        1.3306,
        1.125,
        1.0543,
        0.9658,
        0.9588,
        0.8809,
        0.8598,
        0.7394,
        0.6331,
        0.6652,
        0.5909,
        0.5875,
        0.6195,
        0.6126,
        0.4957,
        0.5065,
        0.5882,
        0.5032,
        0.4608,
        0.4609,
        0.415,
        0.4364,
        0.4117,
        0.3941,
        0.4404,
        0.4334,
        0.4229,
        0.5046,
        0.4409,
        0.4517,
        0.5015,
        0.452,
        0.4309,
        0.4416,
        0.3815,
    ]
)
