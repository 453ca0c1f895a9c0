"""Experiment: rescale the trial's GRF targets so the mean total vertical GRF over the half cycle is
100 % (what a periodic model must have), then fit Continuous (docs/fits.md). An experiment,
not the pipeline. Usage: python tools/grf_weight_experiment.py [pig] [walk] [qual]"""

import dataclasses
import sys

import numpy as np

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))
sys.argv = [sys.argv[0]] + sys.argv[1:]
from gaitlab.pipeline.fit import subject_fit  # noqa: E402 — after the argv edit above
from gaitlab.pipeline.fit import targets as tg  # noqa: E402

orig = tg.from_documents


def scaled(chosen, others=()):
    t = orig(chosen, others)
    tot = t.mean[("grf_percent_bw", "lead", "y")] + t.mean[("grf_percent_bw", "trail", "y")]
    f = 100.0 / np.nanmean(tot[:-1])
    print("   scale", round(f, 4))
    mean = {k: (v * f if k[0] == "grf_percent_bw" else v) for k, v in t.mean.items()}
    return dataclasses.replace(t, mean=mean)


subject_fit.tg.from_documents = scaled
exec(__import__("pathlib").Path(__file__).with_name("continuous_figures.py").read_text())
