"""IQM, standard deviation, bootstrap intervals and the Relative Score against hand computations and against
the paper's own tab:DMC (which settles the population-vs-sample std question)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sslrl.experiments.search import fitness
from sslrl.experiments.stats import bootstrap_ci, iqm, relative_scores, seed_std

# tab:DMC: IQM per task (ball_in_cup, cartpole, cheetah, finger, reacher, walker) and the printed Relative Score.
PAPER_TAB_DMC = """
SAC-NoAug          71.4  224.8  120.9  238.9  204.8   99.6  -8.868
SAC-Aug(88)       510.8  714.2  354.5  771.2  347.9  192.2   0.160
SAC-Aug(100)      541.4  563.4  172.1  724.6  654.4  422.1   0.986
RAD               879.9  786.4  387.9  910.4  508.8  522.1   5.310
DrQ               914.9  692.2  360.4  935.6  713.7  523.9   6.028
DrQ(88)           762.5  508.2  331.7  877.6  395.5  119.2   0.154
DrQ(100)          907.6  675.5  318.8  940.0  627.0  302.9   3.898
CURL              730.0  471.5  215.1  717.8  569.8  442.6   1.128
CURL-w-Action     888.4  537.8  247.7  604.2  521.3  439.9   1.452
CURL-w-Critic     690.9  603.8  233.7  657.0  536.3  443.0   1.320
BYOL              667.7  507.2   70.7  547.3  403.7  449.0  -1.594
DINO              916.9  686.0  198.3  923.1  686.2  414.6   3.957
SimSiam            82.6   67.4    0.7    7.6   72.3   34.1 -12.537
RotationCLS       157.9  336.4  209.7  801.9  540.3  537.0  -0.718
ShuffleCLS        112.2   28.8    0.9   53.0  108.3  127.3 -11.701
SAC+AE            616.1  388.8  291.8  799.0  481.3  402.6   0.566
MAE               251.1  372.8  282.0  669.5  336.9  489.7  -1.635
Extract-Action    871.0  493.9  172.3  870.4  578.3  484.8   2.297
Extract-Reward    598.2  469.8  302.1  828.7  753.2  522.2   3.266
Guess-Action      724.6  495.7  204.6  669.9  578.8  410.6   0.813
Guess-Future       82.4  146.6    0.7  786.5  323.4   74.1  -7.318
Predict-Future    121.5  252.7    0.7  796.7  365.3  112.7  -6.201
Predict-Reward    672.8  517.8  279.1  837.6  796.2  520.1   3.826
Extract-AR        822.2  592.9  225.8  783.0  678.7  458.4   3.042
Guess-AF          329.8  140.7    0.9  880.0  382.9  494.7  -3.421
Predict-FR        750.3  723.2   12.4  861.5  636.1  270.0   0.821
ELo-SAC           831.3  798.7  354.0  835.7  485.2  532.1   4.567
ELo-SACv2         864.6  679.8  414.0  844.0  513.9  555.4   4.901
ELo-SACv3         851.0  612.6  313.9  914.7  625.2  697.4   5.502
"""


def _paper_table() -> tuple[dict[str, dict[str, float]], dict[str, float]]:
    iqms, printed = {}, {}
    for line in PAPER_TAB_DMC.strip().splitlines():
        name, *values, rs = line.split()
        iqms[name] = {f"env{i}": float(v) for i, v in enumerate(values)}
        printed[name] = float(rs)
    return iqms, printed


def test_iqm_is_the_mean_of_the_middle_half():
    assert iqm([1, 2, 3, 4, 5, 6, 7, 8]) == pytest.approx(4.5)  # 3, 4, 5, 6
    # 10 seeds sorted: -50, 1, [2 .. 7], 8, 100: two cut from each end
    assert iqm([100, -50, 1, 2, 3, 4, 5, 6, 7, 8]) == pytest.approx((2 + 3 + 4 + 5 + 6 + 7) / 6)
    assert iqm([1, 2, 3, 100]) == pytest.approx(2.5)
    assert iqm([3.0, 1.0, 2.0]) == pytest.approx(2.0)  # under 4 values nothing is cut: the mean
    assert np.allclose(iqm(np.array([[1, 9], [2, 8], [3, 7], [100, 0]]), axis=0), [2.5, 7.5])


def test_std_over_seeds_is_the_sample_std():
    # [1, 2, 3, 100]: mean 26.5, squared deviations 650.25 + 600.25 + 552.25 + 5402.25 = 7205, / (4 - 1)
    assert seed_std([1, 2, 3, 100]) == pytest.approx(math.sqrt(7205 / 3))
    assert math.isnan(seed_std([5.0]))


def test_relative_score_by_hand():
    iqms = {"A": {"e1": 1, "e2": 10}, "B": {"e1": 2, "e2": 30}, "C": {"e1": 3, "e2": 20}}
    # e1: mean 2, sample std 1 -> -1, 0, 1; e2: mean 20, sample std 10 -> -1, 1, 0
    assert relative_scores(iqms) == pytest.approx({"A": -2.0, "B": 1.0, "C": 1.0})
    # An env where all agents tie adds nothing; an env missing for one agent is left out for all.
    iqms["A"]["e3"] = iqms["B"]["e3"] = iqms["C"]["e3"] = 7.0
    iqms["A"]["e4"] = 1000.0
    assert relative_scores(iqms) == pytest.approx({"A": -2.0, "B": 1.0, "C": 1.0})
    assert all(math.isnan(v) for v in relative_scores({"A": {"e1": 1.0}}).values())


def test_relative_score_reproduces_the_papers_table_with_the_sample_std():
    iqms, printed = _paper_table()
    ours = relative_scores(iqms)
    assert max(abs(ours[a] - printed[a]) for a in printed) < 2e-3  # the table's rounding
    # The population std (ddof=0) would not give the printed numbers.
    matrix = np.array([list(iqms[a].values()) for a in iqms])
    population = ((matrix - matrix.mean(0)) / matrix.std(0)).sum(1)
    assert max(abs(p - printed[a]) for p, a in zip(population, iqms, strict=True)) > 0.1


def test_bootstrap_interval_brackets_the_iqm():
    x = np.array([10.0, 12.0, 9.0, 30.0, 11.0, 10.5, 8.0, 12.5])
    low, high = bootstrap_ci(x, n_resamples=500)
    assert low <= iqm(x) <= high and low < high
    assert bootstrap_ci(x, n_resamples=500) == (low, high)  # seeded
    assert bootstrap_ci([4.0]) == (4.0, 4.0)
    assert bootstrap_ci([2.0, 2.0, 2.0]) == (2.0, 2.0)


def test_search_fitness_is_the_normalised_mean_of_seed_iqms():
    scores = {"a": [1.0, 2.0, 3.0], "b": [10.0, 20.0, 30.0, 40.0]}
    # a: 3 seeds -> mean 2, / 2 = 1; b: IQM of 4 = mean(20, 30) = 25, / 10 = 2.5; mean over envs 1.75
    assert fitness(scores, {"a": 2.0, "b": 10.0}) == pytest.approx(1.75)
    assert fitness({"a": [1.0, 2.0, 3.0]}, {}) == pytest.approx(2.0)
