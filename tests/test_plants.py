"""Plants: the linear car is the existing exact model, the nonlinear car agrees with it
where it should and shows its nonlinearities where it should, the half car decouples."""

import math

import numpy as np
import pytest

import road_env
from road_env.lti import FOHSystem
from road_env.plants import (
    DEFAULT_HALF_CAR,
    HalfCar,
    LinearQuarterCar,
    NonlinearQuarterCar,
    Plant,
    nonlinear_quarter_car,
)

FS = 200.0


def _iso_road(seed: int, road_class: str, duration: float, speed: float = 15.0) -> np.ndarray:
    spec = road_env.Randomisation(road_classes=(road_class,), speed_range=(speed, speed),
                                  parameter_spread=0.0, noise_std=0.0)
    return road_env.draw_road_set(np.random.default_rng(seed), 1, duration=duration, fs=FS,
                                  sensors="sprung", randomisation=spec).road[0]


def _pothole_road(speed: float, depth: float, length: float, duration: float = 2.0
                  ) -> np.ndarray:
    position = speed * np.arange(round(duration * FS)) / FS
    return road_env.event_profile(position, [road_env.RoadEvent("pothole", 5.0, depth, length)])


def _linear_config(**kwargs) -> NonlinearQuarterCar:
    """Every nonlinearity off except tyre lift-off (which small roads never trigger)."""
    return NonlinearQuarterCar(road_env.THESIS_CAR, rebound_factor=1.0, compression_factor=1.0,
                               progression_travel=math.inf, bump_stop_gap=math.inf, **kwargs)


def test_every_plant_satisfies_the_protocol():
    for plant in (LinearQuarterCar(), NonlinearQuarterCar(), HalfCar()):
        assert isinstance(plant, Plant)


def test_linear_plant_is_the_existing_exact_model():
    road = _iso_road(1, "C", 3.0)
    for sensors in road_env.SENSOR_SETS:
        out = LinearQuarterCar(road_env.THESIS_CAR, sensors).measure(road, FS)
        np.testing.assert_array_equal(out, road_env.measure(road_env.THESIS_CAR, sensors,
                                                            road, FS))


def test_nonlinear_with_everything_off_is_exact():
    plant = NonlinearQuarterCar(rebound_factor=1.0, compression_factor=1.0,
                                progression_travel=math.inf, bump_stop_gap=math.inf,
                                tyre_lift_off=False)
    assert plant.is_linear
    road = _iso_road(2, "D", 2.0)
    np.testing.assert_array_equal(plant.measure(road, FS),
                                  road_env.measure(plant.car, "both", road, FS))


def test_nonlinear_agrees_with_linear_within_the_solver_tolerance():
    """States and accelerations of the integrated car against the exact linear solution.

    The tolerance comes from the solver's: each RK45 step keeps its local error within
    ``rtol |x| + atol`` per state; a stable system does not amplify earlier errors, so after
    ``n_steps`` steps the global state error is at most ``n_steps (rtol max|x| + atol)``.
    The accelerations are ``A[2:] x + B[2:] u``, so their error is at most
    ``|A[2:]| @ state_error``.
    """
    plant = _linear_config(integrator="rk45", rtol=1e-7, atol=1e-9)
    road = _iso_road(3, "B", 3.0)
    response = plant.simulate(road, FS)
    assert response.tyre_force.min() > 0  # no lift-off: the model is linear here
    model = road_env.quarter_car_model(plant.car, "both")
    exact_states = FOHSystem(model.A, model.B, np.eye(4), np.zeros(4), 1 / FS).simulate(road)
    exact_accel = road_env.measure(plant.car, "both", road, FS)
    n_steps = response.solver_evaluations / 6  # RK45: six evaluations per step
    atol = plant.atol * np.array([1.0, 1.0, 10.0, 10.0])
    state_bound = n_steps * (plant.rtol * np.abs(exact_states).max(axis=-1) + atol)
    state_error = np.abs(response.states - exact_states).max(axis=-1)
    assert np.all(state_error <= state_bound)
    accel_bound = np.abs(model.A[2:]) @ state_bound
    accel_error = np.abs(plant.measure(road, FS) - exact_accel).max(axis=-1)
    assert np.all(accel_error <= accel_bound)
    # The bound is not vacuous: it is small against the signal.
    assert np.all(accel_bound < 0.02 * np.abs(exact_accel).max(axis=-1))


def test_symmetric_nonlinear_car_is_odd_and_asymmetric_damper_is_not():
    """A symmetric car answers -road with -accelerations; a 3:1 rebound/compression damper
    does not, and the asymmetry is of the damper's size, not the solver's."""
    road = _iso_road(4, "C", 3.0)
    symmetric = _linear_config()
    asym = NonlinearQuarterCar(road_env.THESIS_CAR, rebound_factor=1.5, compression_factor=0.5,
                               progression_travel=math.inf, bump_stop_gap=math.inf)

    def oddness(plant):
        up, down = plant.measure(road, FS), plant.measure(-road, FS)
        return np.linalg.norm(up + down) / np.linalg.norm(up)

    assert oddness(symmetric) < 1e-4
    assert oddness(asym) > 0.05


def test_rebound_damping_slows_the_wheel_dropping_into_a_dip():
    """In a dip the wheel extends (rebound): a stiffer rebound damper drags on the body more."""
    road = _pothole_road(10.0, 0.02, 1.5)
    soft = _linear_config().simulate(road, FS)
    stiff_rebound = NonlinearQuarterCar(road_env.THESIS_CAR, rebound_factor=2.0,
                                        compression_factor=1.0, progression_travel=math.inf,
                                        bump_stop_gap=math.inf).simulate(road, FS)
    # Body pulled down harder by the stiffer rebound damping as the wheel drops.
    assert stiff_rebound.accelerations[0].min() < 1.2 * soft.accelerations[0].min() < 0


def test_tyre_lifts_off_in_a_deep_pothole_at_speed():
    road = _pothole_road(25.0, 0.08, 0.6)
    plant = NonlinearQuarterCar()
    response = plant.simulate(road, FS)
    assert response.airborne.sum() >= 2
    assert response.tyre_force.min() >= 0.0
    # The linear car on the same road would pull the wheel down: negative contact force.
    ideal = NonlinearQuarterCar(tyre_lift_off=False).simulate(road, FS)
    assert ideal.tyre_force.min() < -0.2 * plant.static_tyre_load
    # Airborne, the wheel accelerates at most at g plus what the suspension pulls.
    airborne = response.airborne
    assert np.all(response.accelerations[1][airborne] < 0)


def test_bump_stop_and_progressive_spring_stiffen_a_big_bump():
    position = 20.0 * np.arange(round(1.5 * FS)) / FS
    road = road_env.event_profile(position, [road_env.RoadEvent("bump", 5.0, 0.12, 1.0)])
    free = _linear_config().simulate(road, FS)
    stopped = NonlinearQuarterCar(rebound_factor=1.0, compression_factor=1.0).simulate(road, FS)
    compression = (free.states[1] - free.states[0]).max()
    assert compression > 0.06  # the linear car goes past the bump-stop gap
    assert stopped.accelerations[0].max() > 1.2 * free.accelerations[0].max()


def test_half_car_with_unit_dynamic_index_is_two_quarter_cars():
    """I = m a b decouples the axles exactly; a 40-sample wheelbase delay is exact too."""
    car = HalfCar(pitch_inertia=1000.0 * 1.25 * 1.45)
    assert car.dynamic_index == pytest.approx(1.0)
    speed = car.wheelbase * FS / 40  # 40 samples of delay
    road = _iso_road(5, "C", 3.0, speed=speed)
    axles = car.measure_axles(road, FS, speed)
    front = road_env.measure(car.car, "both", road, FS)
    rear_road = np.concatenate([np.full(40, road[0]), road[:-40]])
    rear = road_env.measure(car.rear_car, "both", rear_road, FS)
    scale = np.abs(front).max()
    np.testing.assert_allclose(axles[0], front, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(axles[1], rear, rtol=0, atol=1e-9 * scale)


def test_half_car_pitch_coupling_matters_and_front_is_near_the_thesis_car():
    road = _iso_road(6, "C", 4.0)
    coupled = DEFAULT_HALF_CAR.measure(road, FS, speed=15.0)
    alone = road_env.measure(DEFAULT_HALF_CAR.car, "both", road, FS)
    difference = np.linalg.norm(coupled - alone, axis=-1) / np.linalg.norm(alone, axis=-1)
    assert 1e-3 < difference[0] < 0.5  # the body feels the rear axle through pitch
    body_hz, wheel_hz = DEFAULT_HALF_CAR.car.undamped_natural_frequencies()
    thesis_body, thesis_wheel = road_env.THESIS_CAR.undamped_natural_frequencies()
    assert abs(body_hz / thesis_body - 1) < 0.05 and abs(wheel_hz / thesis_wheel - 1) < 0.05


def test_half_car_rear_road_is_the_delayed_front_road():
    car = HalfCar()
    t = np.arange(400) / FS
    ramp = np.clip(t - 0.5, 0, None) * 0.1  # linear after 0.5 s: interpolation is exact
    rear = car.rear_road(ramp, FS, speed=11.0)
    expected = np.clip(t - car.wheelbase / 11.0 - 0.5, 0, None) * 0.1
    np.testing.assert_allclose(rear[200:], expected[200:], atol=1e-15)
    with pytest.raises(ValueError, match="speed"):
        car.measure(ramp, FS)


def test_perturbed_plants_draw_like_the_car():
    car = LinearQuarterCar().perturbed(np.random.default_rng(3), 0.1).car
    assert car == road_env.THESIS_CAR.perturbed(np.random.default_rng(3), 0.1)
    nonlinear = NonlinearQuarterCar(rebound_factor=2.0).perturbed(np.random.default_rng(3), 0.1)
    assert nonlinear.car == car and nonlinear.rebound_factor == 2.0
    half = HalfCar().perturbed(np.random.default_rng(3), 0.2)
    assert half != HalfCar() and 0.8 <= half.a / HalfCar().a <= 1.2


@pytest.mark.parametrize(("make", "message"), [
    (lambda: LinearQuarterCar(sensors="roof"), "sensor set"),
    (lambda: NonlinearQuarterCar(rebound_factor=-1.0), "rebound_factor"),
    (lambda: NonlinearQuarterCar(bump_stop_rate=math.nan), "bump_stop_rate"),
    (lambda: NonlinearQuarterCar(integrator="euler"), "integrator"),
    (lambda: NonlinearQuarterCar(max_step=0.0), "max_step"),
    (lambda: HalfCar(a=0.0), "HalfCar.a"),
    (lambda: LinearQuarterCar().measure(np.array([0.0, np.nan]), FS), "finite"),
    (lambda: LinearQuarterCar().measure(np.zeros(5), -1.0), "fs"),
    (lambda: NonlinearQuarterCar().measure(np.zeros(1), FS), "2 samples"),
])
def test_bad_input_is_refused(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_draw_road_set_with_a_linear_plant_is_the_default_bit_for_bit():
    spec = road_env.Randomisation(noise_std=0.05)
    default = road_env.draw_road_set(np.random.default_rng(11), 3, duration=2.0, fs=FS,
                                     randomisation=spec)
    same = road_env.draw_road_set(np.random.default_rng(11), 3, duration=2.0, fs=FS,
                                  randomisation=spec, plant=LinearQuarterCar())
    np.testing.assert_array_equal(same.road, default.road)
    np.testing.assert_array_equal(same.measured, default.measured)
    np.testing.assert_array_equal(same.speeds, default.speeds)
    assert same.cars == default.cars and default.plants is None
    assert [p.car for p in same.plants] == list(default.cars)


def test_draw_road_set_with_another_plant_uses_it():
    spec = road_env.Randomisation(road_classes=("C",), parameter_spread=0.0, noise_std=0.0)
    drawn = road_env.draw_road_set(np.random.default_rng(12), 2, duration=2.0, fs=FS,
                                   randomisation=spec, plant=HalfCar())
    for i in range(2):
        np.testing.assert_array_equal(
            drawn.measured[i], HalfCar().measure(drawn.road[i], FS, drawn.speeds[i]))
    assert drawn.cars[0] == HalfCar().car
    with pytest.raises(ValueError, match="sensor set"):
        road_env.draw_road_set(np.random.default_rng(0), 1, duration=1.0, fs=FS,
                               sensors="sprung", plant=HalfCar())


def test_nonlinear_batch_and_single_drive_agree():
    """The batched right-hand side and the one-drive fast path are the same model."""
    roads = np.stack([_iso_road(13, "D", 2.0), _pothole_road(25.0, 0.08, 0.6)])
    plant = NonlinearQuarterCar(integrator="rk45", rtol=1e-8, atol=1e-10)
    batch = plant.measure(roads, FS)
    rk4 = NonlinearQuarterCar()
    rk4_batch = rk4.measure(roads, FS)
    for i in range(2):
        single = plant.measure(roads[i], FS)
        np.testing.assert_allclose(batch[i], single, rtol=0,
                                   atol=1e-4 * np.abs(single).max())
        np.testing.assert_array_equal(rk4_batch[i], rk4.measure(roads[i], FS))


def test_rk4_agrees_with_the_exact_linear_solution():
    # Every nonlinearity off and no lift-off on this road: RK4 at 0.5 ms steps against the
    # exact first-order-hold solution, to 1e-7 of the peak (RK45 at its defaults: 1e-4).
    plant = _linear_config()
    road = _iso_road(3, "B", 3.0)
    response = plant.simulate(road, FS)
    assert response.tyre_force.min() > 0 and plant.substeps(FS) == math.ceil(1 / (FS * 5e-4))
    exact = road_env.measure(plant.car, "both", road, FS)
    error = np.abs(response.accelerations - exact).max(axis=-1)
    assert np.all(error < 1e-7 * np.abs(exact).max(axis=-1))
    assert response.solver_evaluations == 4 * plant.substeps(FS) * (road.size - 1)


def test_rk4_agrees_with_tight_rk45_through_lift_off_and_the_bump_stop():
    # A rough road at speed and a deep pothole: the tyre leaves the road, the bump stop
    # hits. RK4 against RK45 at tolerances 1000x tighter than its defaults.
    for road in (_iso_road(21, "E", 4.0, speed=25.0), _pothole_road(25.0, 0.10, 0.6)):
        fast = NonlinearQuarterCar().simulate(road, FS)
        reference = NonlinearQuarterCar(integrator="rk45", rtol=1e-9,
                                        atol=1e-11).simulate(road, FS)
        assert reference.airborne.any()
        peak = np.abs(reference.accelerations).max(axis=-1)
        error = np.abs(fast.accelerations - reference.accelerations).max(axis=-1)
        assert np.all(error < 5e-4 * peak)


@pytest.mark.skipif(not nonlinear_quarter_car.COMPILED,
                    reason="road_env._quarter_car not built")
def test_rk4_in_python_is_the_compiled_kernel_number_for_number():
    road = _pothole_road(20.0, 0.08, 0.5)[None, :200]
    constants = NonlinearQuarterCar()._constants()
    compiled = nonlinear_quarter_car.rk4_states(road, FS, 3, constants, compiled=True)
    python = nonlinear_quarter_car.rk4_states(road, FS, 3, constants, compiled=False)
    np.testing.assert_array_equal(python, compiled)
    assert np.abs(compiled).max() > 0



def test_penalty_scores_gains_on_a_nonlinear_plant_set():
    """Tuning for the car that is really there: the penalty takes a plant-drawn set, and the
    nonlinear car's data score the same gains worse than the linear car's on the same roads."""
    spec = road_env.Randomisation(road_classes=("D",), speed_range=(20.0, 20.0),
                                  parameter_spread=0.0, noise_std=0.02)
    sets = {name: road_env.draw_road_set(np.random.default_rng(14), 2, duration=4.0, fs=FS,
                                         randomisation=spec, plant=plant)
            for name, plant in (("linear", LinearQuarterCar()),
                                ("nonlinear", NonlinearQuarterCar()))}
    np.testing.assert_array_equal(sets["linear"].road, sets["nonlinear"].road)
    scores = {name: road_env.TimeDomainPenalty(s, road_env.THESIS_CAR, transient_s=1.0)
              .evaluate(1.0, [3.0, 30.0]).relative_rms for name, s in sets.items()}
    assert scores["nonlinear"] > 1.5 * scores["linear"]
