"""The spacing objective and feasible_rate (issue 21, item 3): against brute force over every
k-subset of small networks, against the physical model's own feasibility test on the paper's
networks, and bad options in one line."""

import itertools

import numpy as np
import pytest

import leaderlab as ll
from leaderlab import LeaderlabError, select_leaders
from leaderlab.cli import main
from leaderlab.dynamics._physical import RADIUS, limit_feasible
from leaderlab.selection._feasible import BODY_RADIUS, feasible_rate_search
from leaderlab.selection._objectives import objective_score
from leaderlab.selection._scoring import exact_rate
from leaderlab.selection._spacing import limit_spacing

THRESHOLD = 2 * RADIUS


def small(seed, n=12):
    """A 1 m square with bodies of 37 mm: some k have feasible sets, some none."""
    return ll.random_geometric_network(n, side=1.0, radius=0.5, seed=seed)


def closest_pair(points):
    """The plain O(n^2) closest pair."""
    d = np.sqrt(((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=-1))
    return d[np.triu_indices(len(points), 1)].min()


def plain_spacing(net, leaders):
    """The limit by a dense solve of L_FF x_F = W_FL x_L, then the plain closest pair."""
    lap = net.laplacian.toarray()
    f = np.setdiff1d(np.arange(net.n), leaders)
    full = net.positions.copy()
    full[f] = np.linalg.solve(lap[np.ix_(f, f)], -lap[np.ix_(f, leaders)] @ net.positions[leaders])
    return closest_pair(full)


def plain_spacings(net, k):
    """``plain_spacing`` of every k-subset in lexicographic order, the solves and closest pairs
    stacked (the same dense solve and O(n^2) closest pair per set, without a Python loop over
    the sets)."""
    sets = np.array(list(itertools.combinations(range(net.n), k)), dtype=np.int64).reshape(-1, k)
    lap = net.laplacian.toarray()
    keep = np.ones((len(sets), net.n), dtype=bool)
    keep[np.arange(len(sets))[:, None], sets] = False
    f = np.nonzero(keep)[1].reshape(len(sets), net.n - k)
    full = np.broadcast_to(net.positions, (len(sets), net.n, 2)).copy()
    if k < net.n:
        rhs = -lap[f[:, :, None], sets[:, None, :]] @ net.positions[sets]
        full[np.arange(len(sets))[:, None], f] = np.linalg.solve(lap[f[:, :, None], f[:, None, :]], rhs)
    d = np.sqrt(((full[:, :, None, :] - full[:, None, :, :]) ** 2).sum(axis=-1))
    iu = np.triu_indices(net.n, 1)
    return d[:, iu[0], iu[1]].min(axis=1)


def test_stacked_spacings_are_the_plain_ones_bit_for_bit():
    net = small(5)
    for k in (1, 6, 11):
        got = plain_spacings(net, k)
        assert got.tolist() == [plain_spacing(net, c) for c in every_set(net, k)]


def every_set(net, k):
    return [np.array(c, dtype=np.int64) for c in itertools.combinations(range(net.n), k)]


def test_the_body_radius_is_the_physical_models():
    assert BODY_RADIUS == RADIUS


@pytest.mark.parametrize("seed", range(3))
def test_spacing_against_a_plain_solve_and_closest_pair(seed):
    net = small(seed)
    for k in (1, 2, 5, 11):
        for leaders in every_set(net, k)[::7]:
            assert objective_score(net, leaders, "spacing") == pytest.approx(plain_spacing(net, leaders),
                                                                              rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_spacing_is_the_physical_models_closest_pair_on_paper_networks(seed):
    net = ll.random_geometric_network(100, seed=seed)
    for method in ("kmeans", "greedy", "max_degree", "random"):
        for k in (1, 4, 9):
            leaders = select_leaders(net, k, method, seed=seed)
            full = net.positions.copy()
            full[np.setdiff1d(np.arange(100), leaders)] = ll.limit_state(net, leaders, net.positions)
            ok, _, closest = limit_feasible(full)
            assert limit_spacing(net, leaders) == closest
            assert ok == (closest >= THRESHOLD)


def test_exhaustive_on_spacing_is_the_brute_force_argmax():
    for seed in range(3):
        net = small(seed, n=11)
        for k in (2, 4, 7):
            scores = np.array([plain_spacing(net, c) for c in every_set(net, k)])
            got = select_leaders(net, k, "exhaustive", objective="spacing")
            assert limit_spacing(net, got) == pytest.approx(scores.max(), rel=1e-9)
            # The tie rule: the lexicographically smallest set of the best score.
            first = every_set(net, k)[int(np.flatnonzero(scores >= scores.max() * (1 - 1e-9))[0])]
            assert got.tolist() == first.tolist()


def test_the_search_methods_take_the_spacing_objective():
    net = small(4, n=12)
    k = 5
    best = max(plain_spacing(net, c) for c in every_set(net, k))
    # huge_random with more samples than sets sees every set: the optimum.
    got = select_leaders(net, k, "huge_random", seed=1, objective="spacing", samples=5000)
    assert limit_spacing(net, got) == pytest.approx(best, rel=1e-9)
    # greedy: each step the best addition by brute force.
    order = [int(select_leaders(net, 1, "greedy", objective="spacing")[0])]
    for _ in range(k - 1):
        cand = [c for c in range(net.n) if c not in order]
        vals = [plain_spacing(net, np.sort(order + [c])) for c in cand]
        order.append(cand[int(np.flatnonzero(np.array(vals) >= max(vals) - 1e-12)[0])])
    assert select_leaders(net, k, "greedy", objective="spacing").tolist() == sorted(order)
    # local_search: no single swap improves its result.
    got = select_leaders(net, k, "local_search", objective="spacing", seed=1)
    value = limit_spacing(net, got)
    for pos in range(k):
        for f in np.setdiff1d(np.arange(net.n), got):
            trial = np.sort(np.concatenate([np.delete(got, pos), [f]]))
            assert plain_spacing(net, trial) <= value + 1e-12


def test_feasible_rate_against_every_subset():
    """On 8 networks x k = 1..11 (88 cases), every k-subset scored: the search never returns an
    infeasible set or a rate above the best feasible one, finds a feasible set wherever more than
    one exists (43 of the 44 cases that have one; the miss has a single feasible set of 924), and
    its rate is the best feasible set's in 34 of the 43 (the worst 26% of the best: seed 2,
    k = 7, 6 feasible sets)."""
    cases = exact = found_all = 0
    worst = 1.0
    for seed in range(8):
        net = small(seed)
        for k in range(1, 12):
            sets = every_set(net, k)
            spacing = plain_spacings(net, k)
            feasible = [c for c, s in zip(sets, spacing) if s >= THRESHOLD]
            res = feasible_rate_search(net, k)
            assert res.threshold == THRESHOLD
            if not feasible:
                assert not res.found and res.status == "none_found" and res.spacing < THRESHOLD
                continue
            cases += 1
            if len(feasible) > 1:
                assert res.found
            if not res.found:
                continue
            found_all += 1
            assert res.status == "feasible" and res.spacing >= THRESHOLD
            assert res.spacing == limit_spacing(net, res.leaders)
            assert res.rate == exact_rate(net, res.leaders)
            best = max(exact_rate(net, c) for c in feasible)
            assert res.rate <= best * (1 + 1e-12)
            exact += res.rate >= best * (1 - 1e-12)
            worst = min(worst, res.rate / best)
    assert cases == 44 and found_all == 43
    assert exact >= 34 and worst >= 0.25


def test_margin_and_radius_move_the_threshold():
    net = small(0)
    wide = feasible_rate_search(net, 7, margin=0.01)
    assert wide.threshold == pytest.approx(2 * RADIUS + 0.01)
    assert not wide.found or wide.spacing >= 2 * RADIUS + 0.01
    tiny = feasible_rate_search(net, 3, radius=1e-6)
    # Bodies of a micrometre fit greedy's own set, where the rate phase starts: at least its rate.
    assert limit_spacing(net, select_leaders(net, 3, "greedy")) >= 2e-6
    assert tiny.found and tiny.rate >= exact_rate(net, select_leaders(net, 3, "greedy"))


def test_found_on_paper_networks_and_feasible_for_the_physical_model():
    net = ll.random_geometric_network(100, seed=1)
    res = feasible_rate_search(net, 9)
    assert res.found
    leaders = select_leaders(net, 9, "feasible_rate")
    assert leaders.tolist() == res.leaders.tolist()
    run = ll.simulate(net, leaders, model="physical", max_steps=0, seed=1)
    assert run.feasible is True
    # The paper's methods' sets on this network are not.
    for method in ("greedy", "kmeans"):
        assert limit_spacing(net, select_leaders(net, 9, method, seed=1)) < THRESHOLD


def test_none_found_is_said_not_substituted(tmp_path):
    net = small(0)
    res = feasible_rate_search(net, 2)
    assert not res.found and res.status == "none_found"
    assert res.to_dict()["status"] == "none_found"
    with pytest.raises(LeaderlabError, match=r"no leader set found with k == 2 .*needs 2 radius \+ margin == 0.074 m"):
        select_leaders(net, 2, "feasible_rate")
    # In a sweep the task is recorded as selection_failed, with that reason.
    config = {"name": "t", "seed": 1, "repetitions": 1, "ks": [2], "models": ["euler"],
              "network": {"generator": "random_geometric", "n": 12, "side": 1.0, "radius": 0.5},
              "methods": {"feasible_rate": {}}}
    ll.run_sweep(config, tmp_path / "r.sqlite", executor="serial", quiet=True)
    rows = ll.read_results(tmp_path / "r.sqlite")
    assert rows["status"].tolist() == ["selection_failed"]
    assert "no leader set found" in rows["reason"].iloc[0]


def test_needs_positions():
    net = ll.Network(small(0).weights)
    with pytest.raises(LeaderlabError, match="needs a network with positions"):
        select_leaders(net, 3, "feasible_rate")
    with pytest.raises(LeaderlabError, match="needs a network with positions"):
        objective_score(net, [0], "spacing")


@pytest.mark.parametrize("option, value, words", [
    ("radius", -0.037, "option radius == -0.037"),
    ("radius", 0.0, "option radius == 0.0"),
    ("margin", -0.01, "option margin == -0.01"),
    ("margin", float("nan"), "option margin == nan"),
    ("max_passes", 0, "option max_passes == 0"),
])
def test_bad_options_one_line(option, value, words):
    with pytest.raises(LeaderlabError, match=words.replace("(", r"\(")) as exc:
        select_leaders(small(0), 3, "feasible_rate", **{option: value})
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("option", ["margin=-0.01", "radius=-1", "radius=inf"])
def test_bad_options_on_the_command_line(tmp_path, capsys, option):
    ll.save_network(small(0), tmp_path / "net.npz")
    code = main(["select", str(tmp_path / "net.npz"), "-k", "3", "--method", "feasible_rate",
                 "--option", option])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert f"option {option.split('=')[0]} ==" in err


def test_restarts_are_seeded_and_never_lose_the_greedy_starts():
    net = small(0)
    base = feasible_rate_search(net, 7)
    more = feasible_rate_search(net, 7, restarts=5, seed=3)
    again = feasible_rate_search(net, 7, restarts=5, seed=3)
    assert more.leaders.tolist() == again.leaders.tolist()
    # The two greedy starts are among the restarts' starts: never a lower rate.
    assert more.found and more.rate >= base.rate
    assert select_leaders(net, 7, "feasible_rate", seed=3, restarts=5).tolist() == \
        select_leaders(net, 7, "feasible_rate", seed=3, restarts=5).tolist()
