# tiny.yaml with the chance constraint at k = 2.3 (tests/test_val_agreement.py): the rows admit
# s wp1 g and refuse the detour s wp1 wp2 g at (wp2, g); at the default k = 3 no path is left.
extends: tiny.yaml
name: tiny
safety: {k_sigma: 2.3}
