"""The section "Changing links": its tables on a known table, and the rate-over-time figure's
data against the runs' own samples."""

import numpy as np
import pandas as pd

import leaderlab as ll
from leaderlab.report._links import lost_share, plot_rate_over_time, prediction_share, rate_over_time


def test_lost_share_and_prediction_share():
    df = pd.DataFrame({"model": ["euler_links"] * 4, "method": ["kmeans", "kmeans", "random", "random"],
                       "lost_followers": [0, 1, 2, 0], "prediction_right": [True, True, False, True]})
    t = lost_share(df)
    got = dict(zip(t["method"], t["lost_share"]))
    assert got == {"kmeans": 0.5, "random": 0.5}
    assert prediction_share(df) == {"euler_links": 0.75}


def test_rate_over_time_draws_the_runs_samples():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    net = ll.random_geometric_network(40, side=6.0, seed=3)
    series = rate_over_time(net, {"a": [0, 1], "b": [2, 9, 20]}, model="euler")
    r = ll.simulate(net, [0, 1], model="euler", radius=3.0)
    assert np.array_equal(series["a"][1], r.info["links"]["rates"])
    fig, ax = plt.subplots()
    lines = plot_rate_over_time(series, ax=ax)
    assert [ln.get_label() for ln in lines] == ["a", "b"]
    assert np.array_equal(lines[0].get_ydata(), series["a"][1])
    plt.close(fig)
