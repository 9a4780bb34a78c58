"""Pair labels from a sweep file or a plug-in reach the sweep and matrix plots as text, not markup."""

import pandas as pd

from tests.report.figure_checks import texts_showing

HOSTILE = r"cost $x$ or $\frac{$"  # mathtext that does not parse, unless escaped


def test_sweep_and_matrix_plots_draw_pair_labels_as_typed(tmp_path, monkeypatch):
    from rcmbench.sweep import summary

    rows = [{"motion": "line", "pair": f"{HOSTILE} / qp{j}", "status": "completed", "peak_d_pivot_mm": 0.1 * (j + 1) * (1 + v),
             "median_step_us": 10.0, "grid_image_noise_px": v} for j in (1, 2) for v in (0.0, 1.0)]
    df = pd.DataFrame(rows)
    real_save, showing = summary.save, {}

    def keep(fig, path):
        showing[path.name] = texts_showing(fig, HOSTILE)
        return real_save(fig, path)

    monkeypatch.setattr(summary, "save", keep)
    paths = summary.sweep_plots(summary.summarize(df), tmp_path) + summary.matrix_heatmaps(df, tmp_path)
    assert paths and all(p.stat().st_size for p in paths)
    assert "peak_d_pivot_mm__image_noise_px" in showing and "heatmap_peak_d_pivot_mm" in showing
    assert all(showing.values()), {k: bool(v) for k, v in showing.items()}
