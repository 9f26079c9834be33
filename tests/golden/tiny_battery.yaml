# tiny.yaml with a battery (tests/test_compiler*.py).
extends: tiny.yaml
name: tiny
battery: {charge: 80, k: 0.11, c0: 101, threshold: 20}
