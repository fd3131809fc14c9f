"""The equations of Dong & Cao (2022) as vectorised NumPy functions (``docs/model.md``)."""
