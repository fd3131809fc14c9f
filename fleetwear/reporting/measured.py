"""The page of ``fleetwear validate`` with a growth file: the model's growth against repeated
measurements, per wheel and overall (:mod:`fleetwear.analysis.growth_check`)."""
from __future__ import annotations

from pathlib import Path

from ..io.atomic import replacing
from .htmlkit import CSS, table_html, esc, fmt


def growth_check_page(check: dict) -> str:
    """A self-contained HTML page of a growth check's dict."""
    lo, hi = check["band"]
    rows = [[str(r["wheel_id"]), esc(r["from"]), esc(r["to"]), fmt(r["distance_km"]), str(r["measured_order"]),
             str(r["predicted_order"]), "yes" if r["hit"] else "no", fmt(r["level_error_db"]),
             fmt(r["growth_correlation"])] for r in check["wheels"]]
    parts = [f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>Growth check</title>'
             f"<style>{CSS}</style></head><body><h1>Growth against repeated measurements</h1>",
             f"<p>{esc(check['file'])}: {check['pairs']} wheel(s) run by the model ({esc(check['preset'])}, "
             f"{esc(check['growth_model'])}, {fmt(check['speed_kmh'])} km/h) from their first campaign's "
             f"profile to each later campaign, orders {lo}-{hi}.</p>",
             table_html(["overall", "value"], [["dominant-order hit rate", fmt(check["hit_rate"])],
                                           ["mean level error [dB]", fmt(check["level_error_db"])],
                                           ["growth-rate correlation (pooled r)", fmt(check["growth_correlation"])]]),
             "<h2>Per wheel</h2>",
             table_html(["wheel", "from", "to", "km", "measured order", "predicted order", "hit", "level error [dB]",
                     "growth r"], rows, num_cols=(0, 3, 4, 5, 7, 8)),
             "</body></html>"]
    return "\n".join(parts)


def write_growth_check(check: dict, path) -> Path:
    """Write :func:`growth_check_page` to ``path`` (a temporary name, renamed)."""
    path = Path(path)
    with replacing(path) as tmp:
        tmp.write_text(growth_check_page(check), encoding="utf-8")
    return path
