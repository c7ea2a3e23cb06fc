import gymnasium as gym
import numpy as np
import pytest

from sim_twin.reacher_env import ENV_ID, make_env


@pytest.fixture(scope="module")
def env() -> gym.Env:
    environment = make_env(seed=0, fast_render=True)
    yield environment
    environment.close()


def test_spaces_and_attributes_follow_the_paper_setting(env: gym.Env) -> None:
    assert env.observation_space == gym.spaces.Box(0, 255, (6, 100, 100), np.uint8)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    assert env.get_wrapper_attr("frame_stack") == 1 and env.get_wrapper_attr("action_repeat") == 1
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert {"distance_mm", "success"} <= set(info)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and not terminated and not truncated
    assert reward in (1.0, -1e-3) and info["success"] == (reward == 1.0)


def test_the_gymnasium_id_builds_the_env() -> None:
    registered = gym.make(ENV_ID, seed=1, fast_render=True, image_size=32)
    assert registered.observation_space.shape == (6, 32, 32)
    registered.close()


def test_reward_is_one_when_the_tip_is_over_the_cube(env: gym.Env) -> None:
    env.reset(seed=5)
    twin = env.unwrapped.twin
    for _ in range(40):
        offset = twin.cube_position_mm() - twin.position_mm()
        action = np.clip(offset / env.unwrapped.task.config.max_step_mm, -1, 1)
        _, reward, _, _, info = env.step(action.astype(np.float32))
    assert reward == 1.0 and info["success"] and info["distance_mm"] < 30.0
    # The tip never goes below the cube's top: the cube did not move.
    assert twin.position_mm()[2] >= twin.cube_size_mm + 4.5


def test_episodes_are_truncated_after_200_steps(env: gym.Env) -> None:
    env.reset(seed=0)
    zero = np.zeros(3, np.float32)
    for step in range(1, 201):
        _, _, terminated, truncated, _ = env.step(zero)
        assert not terminated and truncated == (step == 200)


def test_invalid_actions_raise_clear_errors(env: gym.Env) -> None:
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0, 0], np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2, np.float32))


def _rollout(environment: gym.Env, seed: int, steps: int = 5) -> list[np.ndarray]:
    obs, _ = environment.reset(seed=seed)
    frames = [obs]
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, 3)).astype(np.float32)
    for action in actions:
        frames.append(environment.step(action)[0])
    return frames


def test_same_seed_same_trajectory_and_initial_states_vary(env: gym.Env) -> None:
    other = make_env(seed=0, fast_render=True)
    try:
        for a, b in zip(_rollout(env, 11), _rollout(other, 11), strict=True):
            np.testing.assert_array_equal(a, b)
    finally:
        other.close()
    cubes = []
    for _ in range(5):
        cubes.append(env.reset()[1]["cube_mm"])
    assert np.ptp(np.array(cubes)[:, :2], axis=0).min() > 10.0


def test_observations_share_no_memory(env: gym.Env) -> None:
    first, _ = env.reset(seed=2)
    second = env.step(np.zeros(3, np.float32))[0]
    assert not np.shares_memory(first, second)


def test_generator_state_round_trip_replays_the_episodes(env: gym.Env) -> None:
    env.reset(seed=9)
    saved = env.state_dict()
    expected = [env.reset()[1]["cube_mm"] for _ in range(3)]
    env.load_state_dict(saved)
    np.testing.assert_allclose([env.reset()[1]["cube_mm"] for _ in range(3)], expected)


def test_frame_stack_and_action_repeat_wrappers() -> None:
    stacked = make_env(seed=0, fast_render=True, image_size=24, frame_stack=3, action_repeat=2)
    try:
        obs, _ = stacked.reset(seed=0)
        assert obs.shape == (18, 24, 24) and stacked.get_wrapper_attr("frame_stack") == 3
        assert stacked.get_wrapper_attr("action_repeat") == 2
        obs2, reward, *_ = stacked.step(np.zeros(3, np.float32))
        np.testing.assert_array_equal(obs2[:12], obs[6:])
        assert reward == pytest.approx(-2e-3)
    finally:
        stacked.close()


def test_drop_reset_mode_uses_the_physical_routine() -> None:
    dropping = make_env(seed=4, fast_render=True, image_size=32, reset_mode="drop")
    try:
        for _ in range(2):
            _, info = dropping.reset()
            assert info["reset_attempts"] >= 1 and not info["reset_fallback"]
            twin = dropping.unwrapped.twin
            np.testing.assert_allclose(twin.position_mm(), (200.0, 0.0, 130.0), atol=0.5)
    finally:
        dropping.close()


def test_state_mode_gives_tip_and_cube_in_metres_and_renders_nothing() -> None:
    env = make_env("reacher", seed=2, obs_mode="state")
    twin = env.unwrapped.twin

    def no_render(*args, **kwargs):
        raise AssertionError("obs_mode=state rendered a camera")

    twin.render = no_render  # a spy: the state mode must never reach the renderer
    try:
        space = env.observation_space
        assert space.shape == (6,) and space.dtype == np.float32 and space.is_bounded()
        # the tip box (x 160..280, y -110..110, z 30..140 mm above the table) widened by 20 mm, in metres
        table = twin.table_height_mm
        np.testing.assert_allclose(space.low[:3], np.array([140.0, -130.0, table + 10.0]) / 1000, atol=1e-6)
        np.testing.assert_allclose(space.high[:3], np.array([300.0, 130.0, table + 160.0]) / 1000, atol=1e-6)
        assert env.get_wrapper_attr("frame_stack") == 1 and env.get_wrapper_attr("action_repeat") == 1
        obs, _ = env.reset(seed=2)
        for _ in range(3):
            assert obs.dtype == np.float32 and env.observation_space.contains(obs)
            np.testing.assert_allclose(obs[:3], twin.position_mm() / 1000, atol=1e-6)
            np.testing.assert_allclose(obs[3:], twin.cube_position_mm() / 1000, atol=1e-6)
            obs, *_ = env.step(np.array([0.5, -0.5, -1.0], np.float32))
    finally:
        env.close()
    with pytest.raises(ValueError, match="obs_mode"):
        make_env("reacher", obs_mode="depth")


def test_reacher_easy_is_a_task_with_its_own_parameters() -> None:
    from sim_twin.reacher_task import TASKS, ReacherConfig

    easy, hard = TASKS["reacher_easy"](), TASKS["reacher"]()
    assert easy.distance_threshold_mm == 50.0 and hard.distance_threshold_mm == 30.0
    assert easy.move_box_mm.high[2] == 80.0 and easy.start_mm[2] == 70.0
    assert easy.move_box_mm.low == hard.move_box_mm.low and easy.start_mm[:2] == hard.start_mm[:2]
    assert TASKS["reacher_easy"](distance_threshold_mm=40.0).distance_threshold_mm == 40.0  # overridable
    with pytest.raises(ValueError, match="outside the move box"):
        ReacherConfig(move_box_mm=easy.move_box_mm, start_mm=hard.start_mm)  # 130 mm start under an 80 mm ceiling
    env = make_env("reacher_easy", seed=0, obs_mode="state")
    obs, _ = env.reset(seed=0)
    assert obs[2] == pytest.approx((env.unwrapped.twin.table_height_mm + 70.0) / 1000, abs=2e-3)
    env.close()
