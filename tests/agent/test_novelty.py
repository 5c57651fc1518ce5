"""Novelty detection and re-clustering: false triggers rare on stationary streams, a step change found.

The streams are synthetic reservoir features: Gaussian clusters in 20 dimensions, so the
statistic's law under stationarity is known from the construction: a window of the
pre-learning's distribution lies beyond its cluster's radius (the 95th percentile of the
members' distances) with probability 0.05, up to the percentile's sampling error.
"""

import numpy as np
import pytest
from scipy.stats import binom

from agent.clustering import ContextClusters
from agent.generative_model import GenerativeModel
from agent.online_clusters import OnlineClusters
from agent.reclustering import with_new_outcome
from agent.settings import NoveltySettings, SettingsError, parse_settings
from agent.signal_norm import SignalNormLevels, signal_energy

DIMENSIONS, PRELEARNING = 20, 900
MEANS = 8.0 * np.eye(3, DIMENSIONS)  # three clusters, 8 standard deviations apart


def stream(rng, n, means=MEANS):
    """``n`` features of randomly chosen clusters of ``means``, unit variance per dimension."""
    return means[rng.integers(len(means), size=n)] + rng.standard_normal((n, DIMENSIONS))


def online(seeds, settings: NoveltySettings) -> OnlineClusters:
    """Clusters fitted on each seed's stationary pre-learning, as ActiveInferencePolicy.prelearn fits them."""
    features = np.stack([stream(np.random.default_rng([s, 0]), PRELEARNING) for s in seeds])
    clusters = ContextClusters(3, random_state=seeds).fit(features)
    assigned = clusters.predict(features)
    energy = np.ones(features.shape[:2]) + 0.1 * np.arange(PRELEARNING)[None] / PRELEARNING
    norm = SignalNormLevels().fit(energy, assigned, 3)
    return OnlineClusters(settings, clusters, features, assigned, norm)


def observed(detector: OnlineClusters, streams: np.ndarray, key: str = "novelty_triggered") -> np.ndarray:
    """``(T, B)`` the column ``key`` of every window of streams ``(B, T, N)``."""
    energy = np.ones(streams.shape[0])
    return np.stack([detector.observe(streams[:, t], energy)[0][key] for t in range(streams.shape[1])])


def triggers(detector: OnlineClusters, streams: np.ndarray) -> np.ndarray:
    return observed(detector, streams)


def test_a_stationary_stream_triggers_rarely_within_the_binomial_bound():
    # threshold 1: a window exceeds it with p = 0.05 (<= 0.07 allowing for the 95th percentile's
    # error on ~300 members); a stream of T windows triggers with probability <= T p^w (union
    # bound over the run's start); over M streams the count is Binomial(M, <= T p^w)
    seeds, T, w = list(range(200)), 300, 3
    detector = online(seeds, NoveltySettings(enabled=True, threshold=1.0, windows=w, max_clusters=6))
    streams = np.stack([stream(np.random.default_rng([s, 1]), T) for s in seeds])
    fired = triggers(detector, streams).any(axis=0)
    # the statistic is calibrated as constructed: about 5 % of stationary windows beyond the radius
    calibration = online(seeds[:20], NoveltySettings(enabled=True, threshold=1e9, windows=w, max_clusters=6))
    beyond = (observed(calibration, streams[:20], "novelty_statistic") > 1.0).mean()
    assert 0.03 < beyond < 0.07
    per_stream = T * 0.07**w
    assert fired.sum() <= binom.ppf(1 - 1e-6, len(seeds), per_stream)
    # and a detector that ignored the run length (one window above the threshold) would fire on nearly every stream
    assert 1 - (1 - 0.05) ** T > 0.99


def test_a_step_change_triggers_after_the_run_and_its_cluster_absorbs_the_new_regime():
    seeds, w, start = list(range(50)), 4, 100
    detector = online(seeds, NoveltySettings(enabled=True, threshold=1.5, windows=w, max_clusters=4))
    new_regime = 8.0 * np.eye(1, DIMENSIONS, 5)  # a fourth cluster, as far from each of the three
    streams = np.stack(
        [
            np.concatenate(
                [stream(np.random.default_rng([s, 2]), start), stream(np.random.default_rng([s, 3]), 200, new_regime)]
            )
            for s in seeds
        ]
    )
    fired = triggers(detector, streams)
    # the first window of the new regime is already novel: it triggers at the run's last window, every seed
    first = fired.argmax(axis=0)
    assert (fired[:start].sum(axis=0) == 0).mean() >= 0.95  # stationary before it (see the bound above)
    assert np.all(first[fired[:start].sum(axis=0) == 0] == start + w - 1)
    # the new cluster takes the regime: no second trigger after it, and the count reached the bound
    assert np.all(fired[start + w :].sum(axis=0) == 0)
    assert np.all(detector.clusters.n_clusters_ == 4)


def test_at_the_bound_a_trigger_is_logged_but_no_cluster_is_added():
    seeds, w = [0, 1], 2
    detector = online(seeds, NoveltySettings(enabled=True, threshold=1.5, windows=w, max_clusters=4))
    far = [8.0 * np.eye(1, DIMENSIONS, 5), 8.0 * np.eye(1, DIMENSIONS, 9)]
    energy = np.ones(2)
    logged = []
    for regime in far:
        for _ in range(w):
            columns, grown = detector.observe(np.repeat(regime, 2, axis=0), energy)
            logged.append((bool(columns["novelty_triggered"].all()), grown, columns["n_clusters"].tolist()))
    assert logged[1] == (True, [0, 1], [4, 4])  # the first new regime: a cluster each
    assert logged[3] == (True, [], [4, 4])  # the second: triggered, logged, at the bound


def test_a_new_outcome_leaves_every_other_count_as_it_was_bit_for_bit():
    settings = parse_settings({"agent": {"novelty": {"enabled": True, "max_clusters": 5}}}, (4,))
    model = GenerativeModel.from_settings(settings.agent, (4,), 6)
    rng = np.random.default_rng(7)
    pA = np.zeros((5, 4, 3), np.float32)
    pA[:3] = rng.gamma(2.0, 3.0, (3, 4, 3)).astype(np.float32)  # learned counts of the three clusters
    counts, A = with_new_outcome(model, 0, pA, seed=11, outcome=3)
    assert counts.dtype == np.float32 and np.array_equal(counts[:3], pA[:3]) and np.array_equal(counts[4], pA[4])
    # the new outcome is uninformative: the initial law for 4 outcomes, 1/4 + N(0, 5e-4), per state
    assert np.abs(counts[3] - 0.25).max() < 6 * np.sqrt(5e-4)
    assert np.allclose(A.sum(axis=0), 1.0, atol=1e-6) and np.allclose(A[:4], counts[:4] / counts.sum(axis=0), rtol=1e-6)


def test_with_novelty_the_initial_cluster_modality_is_todays_padded_with_reserve_outcomes_of_zero_counts():
    off = parse_settings({}, (4,))
    on = parse_settings({"agent": {"novelty": {"enabled": True, "max_clusters": 5}}}, (4,))
    A_off = GenerativeModel.from_settings(off.agent, (4,), 6).observation_model([3, 4])
    model = GenerativeModel.from_settings(on.agent, (4,), 6)
    A_on = model.observation_model([3, 4])
    assert A_on[0].shape == (2, 5, 4, 3) and np.array_equal(A_on[0][:, :3], A_off[0])
    assert np.all(A_on[0][:, 3:] == 0.0) and np.all(model.observation_prior(A_on)[0][:, 3:] == 0.0)
    assert np.array_equal(A_on[1], A_off[1])  # the signal norm is untouched


@pytest.mark.parametrize(
    "novelty, message",
    [
        (
            {"enabled": True, "max_clusters": 3},
            "agent.novelty: max_clusters = 3 leaves no room above context_slots = 3",
        ),
        ({"threshold": 0}, "agent.novelty.threshold: Input should be greater than 0"),
        ({"statistic": "free_energy"}, "agent.novelty.statistic: Input should be 'distance'"),
        ({"enabled": 1}, "agent.novelty.enabled: Input should be a valid boolean"),
    ],
)
def test_novelty_settings_are_checked(novelty, message):
    with pytest.raises(SettingsError, match=message.replace(".", r"\.").replace("(", r"\(")):
        parse_settings({"agent": {"novelty": novelty}}, (4,))


def test_the_signal_energy_of_the_new_cluster_sets_its_own_percentiles():
    detector = online([0], NoveltySettings(enabled=True, threshold=1.5, windows=3, max_clusters=4))
    regime = 8.0 * np.eye(1, DIMENSIONS, 5)
    energies = [signal_energy(np.full((1, 2, 2), v)) for v in (2.0, 3.0, 4.0)]  # 4, 9, 16
    for energy in energies:
        detector.observe(regime, energy)
    norm = detector.signal_norm
    assert norm.lower_.shape == (1, 4)
    assert np.allclose([norm.lower_[0, 3], norm.upper_[0, 3]], np.percentile([4.0, 9.0, 16.0], [10, 90]))


def test_the_policy_recluster_a_pattern_pre_learning_never_saw_and_observes_it_as_its_new_cluster():
    from agent_synthetic_environment import SyntheticContexts

    from agent import ActiveInferencePolicy

    seeds, onset, w = [0, 1], 20, 5
    env = SyntheticContexts(seeds)
    settings = {
        "encoder": {"reservoir_size": 50},
        "agent": {"novelty": {"enabled": True, "windows": w, "max_clusters": 5}},
        "schedule": {"prelearning": 200, "active": 40},
    }
    policy = ActiveInferencePolicy((4,), 3, 10, settings, "aif", seeds)
    policy.prelearn(*env.prelearning(200)[:2])
    actions, noise = policy.initial_actions(), np.random.default_rng(5)
    reports = []
    for t in range(onset + 20):
        windows = env.step(actions[:, 0])
        if t >= onset:  # every channel alike and strong: a pattern none of the three contexts makes
            windows = 3.0 * (1 + 0.05 * noise.standard_normal(windows.shape))
        if t == onset:
            before = policy.snapshot()["pA_context_cluster"]
        actions, report = policy.act(windows, actions)
        reports.append(report)
    triggered = np.stack([r["novelty_triggered"] for r in reports])
    clusters = np.stack([r["obs_context_cluster"] for r in reports])
    assert triggered[:onset].sum() == 0 and np.array_equal(triggered.sum(axis=0), [1, 1])  # once per seed
    first = triggered.argmax(axis=0)
    # within a run of the onset (a run may start on the last stationary windows, as here)
    assert np.all(first >= onset) and np.all(first <= onset + w + 4)
    for b, t in enumerate(first):  # from the window after its trigger, the seed observes its new cluster
        assert reports[t]["n_clusters"][b] == 4 and np.all(clusters[t + 1 :, b] == 3)
    # the reserve outcome had no count until then; the fifth (still reserve) has none after
    assert np.all(before[:, 3:] == 0.0)
    after = policy.snapshot()["pA_context_cluster"]
    assert np.all(after[:, 3] > 0.0) and np.all(after[:, 4] == 0.0)


def test_surprise_is_the_marginal_likelihood_summed_over_every_joint_state():
    from agent.surprise import empirical_prior, surprise

    rng = np.random.default_rng(3)
    sizes, batch = (4, 3), 2
    A = [
        rng.dirichlet(np.ones(5), size=(batch, 4, 3)).transpose(0, 3, 1, 2),
        rng.dirichlet(np.ones(6), size=(batch, 3)).transpose(0, 2, 1),
    ]
    dependencies = [[0, 1], [1]]
    B = [np.stack([rng.dirichlet(np.ones(n), size=(n, 2)).transpose(2, 0, 1) for _ in range(batch)]) for n in sizes]
    q = [rng.dirichlet(np.ones(n), size=batch) for n in sizes]
    actions = np.array([[1, 0], [0, 1]])
    prior = empirical_prior(B, q, actions, [np.full((batch, n), 1.0 / n) for n in sizes], first=False)
    outcomes = [np.array([4, 0]), np.array([2, 5])]
    got = surprise(A, outcomes, prior, dependencies)
    for b in range(batch):
        p = [B[f][b][:, :, actions[b, f]] @ q[f][b] for f in range(2)]
        total = sum(
            p[0][i] * p[1][j] * A[0][b, outcomes[0][b], i, j] * A[1][b, outcomes[1][b], j]
            for i in range(4)
            for j in range(3)
        )
        assert got[b] == pytest.approx(-np.log(total), rel=1e-12)


def test_the_first_surprise_of_a_flat_model_is_the_log_of_its_outcomes_in_use():
    from agent_synthetic_environment import SyntheticContexts

    from agent import ActiveInferencePolicy

    env = SyntheticContexts([0, 1])
    settings = {"encoder": {"reservoir_size": 30}, "agent": {"novelty": {"enabled": True, "max_clusters": 5}}}
    policy = ActiveInferencePolicy((4,), 3, 10, settings, "aif", [0, 1])
    policy.prelearn(*env.prelearning(60)[:2])
    _, report = policy.act(env.step(np.zeros(2, int)), policy.initial_actions())
    # A is flat up to N(0, 5e-4) noise: p(o) = 1/3 clusters in use x 1/6 levels; the reserve outcomes count nothing
    assert report["novelty_surprise"] == pytest.approx(np.log(3 * 6), abs=0.2)
    assert list(report) == list(policy.report_template())
