"""``python -m mavshared``: how the per-step core runs here (compiled or plain Python)."""

from mavshared.compiled import status, summary

for name, compiled in status().items():
    print(f"{name:32s} {'compiled' if compiled else 'plain Python'}")
print(summary())
