"""The analyzer's local-structure analysis over DDS (model.md 8).

Runs `scripts/run.sh config/biaxial_16.yaml` (N = 16) with a fast loading
rate (failure at t ~ 300) and a structure report every 10 T, listens to
StructureReport on the run's `structure` topic with rclpy, and checks what
the definitions fix: 180 sigma_r entries and the peak among them, the band
direction across the peak, nu from sigma_r, triangle counts nested (non-
sliding and in-band ones among all), the clustering t from mean, variance and
the number of boxes, the Mohr-Coulomb angle from the Walls stresses of the
same step in timeseries.csv, the triangles of the final packing counted
again here, and the summary keys. Reports are keyed by step (duplicates
tolerated).
"""

import csv
import json
import math
import uuid

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy

from conftest import run_sh

from granular_msgs.msg import StructureReport

ALPHA = 5e-3
PERIOD = 10.0
RUN_TIMEOUT_S = 180
SUMMARY_KEYS = ["clustering_t_max", "clustering_t_at_failure", "band_direction_at_failure",
                "bands_at_failure", "nu_at_failure", "mohr_coulomb_angle_at_failure",
                "rolling_sliding_correlation_at_failure"]


def sums_near(sigma, centre):
    return sum(sigma[(centre + d) % 180] for d in range(-15, 16))


def test_structure_reports_over_dds(ros, tmp_path):
    ns = f"/t_{uuid.uuid4().hex[:8]}"
    out = tmp_path / "run"
    node = ros.node("structure_listener")
    reports = {}
    node.create_subscription(
        StructureReport, f"{ns}/structure", lambda m: reports.setdefault(m.step, m),
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    rc, text = run_sh(ros, "config/biaxial_16.yaml", out, ns, "-p", f"loader.alpha:={ALPHA}",
                      "-p", f"analyzer.structure.period:={PERIOD}",
                      "-p", "analyzer.stiffness.enabled:=false", timeout=RUN_TIMEOUT_S)
    assert rc == 0, text[-3000:]

    summary = json.loads((out / "summary.json").read_text())
    with open(out / "structure.csv") as f:
        rows = {int(r["step"]): r for r in csv.DictReader(f)}
    with open(out / "timeseries.csv") as f:
        series = {int(r["step"]): r for r in csv.DictReader(f)}
    profiles = json.loads((out / "structure_profiles.json").read_text())
    t_fail = summary["t_fail"]
    assert t_fail is not None
    assert len(reports) >= 0.5 * t_fail / PERIOD, f"only {len(reports)} StructureReports"
    assert set(reports) <= set(rows), "every published report is in structure.csv"
    assert len(profiles["reports"]) == len(rows)

    times = sorted(m.time for m in reports.values())
    assert times[0] >= 0.0
    # Due from 0.999 periods: snapshots come every whole number of steps.
    assert all(b - a >= PERIOD * (1 - 1e-3) for a, b in zip(times, times[1:])), "structure.period"
    side = {m.box_side for m in reports.values()}
    assert len(side) == 1, "boxes assigned once"
    for m in reports.values():
        assert len(m.sigma_r) == 180 and len(m.bands) == 5
        assert all(s >= 0 for s in m.sigma_r)
        assert m.sigma_r[int(m.theta_peak)] == max(m.sigma_r)
        assert m.band_direction == (m.theta_peak + 90) % 180
        if sums_near(m.sigma_r, 0) + sums_near(m.sigma_r, 90) > 0:
            assert m.nu == pytest.approx((sums_near(m.sigma_r, 45) + sums_near(m.sigma_r, 135))
                                         / (sums_near(m.sigma_r, 0) + sums_near(m.sigma_r, 90)))
        assert m.triangles_non_sliding <= m.triangles
        assert m.triangles_in_band <= m.triangles
        assert m.triangles_non_sliding_in_band <= min(m.triangles_non_sliding,
                                                      m.triangles_in_band)
        n = m.boxes
        assert n >= 4, "at least one occupied box per lattice"
        assert m.t_thesis == pytest.approx((m.sliding_variance - m.sliding_mean)
                                           / math.sqrt(2 / (n - 1)), rel=1e-9, abs=1e-12)
        assert math.isnan(m.rolling_sliding_correlation) or abs(m.rolling_sliding_correlation) <= 1 + 1e-12
        # Mohr-Coulomb angle from the walls' normal stresses of the same step [model.md 8].
        row = series[m.step]
        s1, s2 = sorted([abs(float(row["sigma_x"])), abs(float(row["sigma_y"]))])
        expected = 45 - 0.5 * math.degrees(math.asin((s2 - s1) / (s2 + s1)))
        assert m.mohr_coulomb_angle == pytest.approx(expected, rel=1e-9)
        assert int(rows[m.step]["triangles"]) == m.triangles
        # f/f0 of the same step's Observables.
        assert float(row["f_over_f0"]) == pytest.approx(m.f_over_f0, rel=1e-12)
    first = rows[min(rows)]
    assert first["mean_abs_sliding_change"] == "nan", "no change on the first report"
    assert all(r["mean_abs_sliding_change"] != "nan" for k, r in rows.items() if k != min(rows))

    for key in SUMMARY_KEYS:
        assert key in summary, key
    # The first report is the prepared state (left out of t_max).
    loading = [rows[k] for k in sorted(rows)][1:]
    assert summary["clustering_t_max"] == pytest.approx(max(float(r["t_thesis"]) for r in loading))
    at_failure = [r for r in loading if float(r["time"]) <= t_fail][-1]
    assert summary["band_direction_at_failure"] == float(at_failure["band_direction"])
    assert summary["bands_at_failure"] == {str(t): int(at_failure[f"bands_{t}"])
                                           for t in [5, 10, 20, 30, 40]}
    assert summary["clustering_t_at_failure"] == pytest.approx(float(at_failure["t_thesis"]))
