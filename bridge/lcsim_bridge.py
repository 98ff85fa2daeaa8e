"""lcsim's narrow bridge over libsumo: start(config), step(cmd) -> dict, close().

The Rust side (src/cosim/bridge.rs) embeds this file and calls it from the worker process
that owns the simulation (libsumo holds one simulation per process). Everything here speaks
SUMO's own frames: positions are the front bumper in network coordinates (m), angles are
navigational degrees (0 = north, clockwise). Converting to lcsim's centre/yaw frame is done
once, in src/cosim/frames.rs.

Errors are raised as ordinary Python exceptions (libsumo's TraCIException, or BridgeError
for what this module checks itself); the Rust side turns them into CosimError values.
"""

import random

import libsumo
from libsumo import constants as _tc

_vehicle = libsumo.vehicle
_simulation = libsumo.simulation

# Read through subscriptions: one getAllSubscriptionResults() per step instead of four
# getters per vehicle (measured: 8 us instead of 15-18 us for the four Table II vehicles).
_POS, _ANGLE, _SPEED, _LANE = (
    _tc.VAR_POSITION,
    _tc.VAR_ANGLE,
    _tc.VAR_SPEED,
    _tc.VAR_LANE_INDEX,
)
_LANE_ID, _LAT = _tc.VAR_LANE_ID, _tc.VAR_LANEPOSITION_LAT
_VARS = [_POS, _ANGLE, _SPEED, _LANE]
_EGO_VARS = _VARS + [_LANE_ID, _LAT]


# Speed factor given to an externally driven ego (see start()).
_EXTERNAL_SPEED_FACTOR = 10.0


class BridgeError(Exception):
    """A condition this bridge checks itself (e.g. the ego never appeared)."""


# The param (on a vehicle or its vType) that makes a vehicle a fleet ego, naming its
# controller.
_CONTROLLER_PARAM = "lcsim.controller"
# Params (on a vehicle or its vType) that set a fleet ego's driver, read as it departs:
# its aggressiveness ("auto" or rho_e) and its lane rule.
_DRIVER_PARAMS = (_CONTROLLER_PARAM, "lcsim.rho_e", "lcsim.lane_rule")


class _State:
    def __init__(
        self, ego_id, ego_external, hold_traffic_speed, traffic_lane_changes, fleet, share, seed
    ):
        self.ego_id = ego_id
        # The other vehicles lcsim drives (the fleet), taken over as each departs: those
        # named, those marked with _CONTROLLER_PARAM, and a share of the others drawn
        # from the run's seed and each vehicle's id (the same vehicles for the same seed).
        self.named = set(fleet)
        self.fleet = set()
        self.share = share
        self.seed = seed
        # (id, (controller, rho_e, lane_rule) params, route geometry) of the fleet egos
        # taken over in this step
        self.joined = []
        self.fleet_speed_factor = {}  # fleet ego id -> its own speed factor
        self.fleet_external = set()  # fleet egos whose speed factor was raised
        self.ego_external = ego_external
        self.hold_traffic_speed = hold_traffic_speed
        self.traffic_lane_changes = traffic_lane_changes and not hold_traffic_speed
        self.dims = {}  # vehicle id -> (length, width), read once at departure
        self.lane_width = {}  # lane id -> width (m)
        self.ego_gone = False
        self.step_length = _simulation.getDeltaT()
        # The ego's own speed factor, read before an external ego's is raised (see start()).
        self.speed_factor = None
        self.speed_factor_raised = False
        self.desired_by_lane = {}  # (vehicle id, lane id) -> its desired speed there (m/s)


_state = None


def version():
    """SUMO's version string, e.g. 'SUMO 1.28.0'."""
    return libsumo.getVersion()[1]


def start(config):
    """Start SUMO from a validated configuration written by lcsim.

    config keys: sumocfg (path of the .sumocfg lcsim wrote; it names every input and
    output file), ego_id, ego_external (True: lcsim moves the ego, SUMO's speed and
    lane-change control of it are off; False: SUMO drives it), hold_traffic_speed (True:
    every other vehicle keeps its departure speed and lane), traffic_lane_changes (False:
    the other vehicles keep their lanes; SUMO's car-following still drives them).

    Runs the first simulation step, which inserts the vehicles departing at the begin, and
    then steps on (the warm-up: traffic fills the road, SUMO drives everyone) until the ego
    has departed, for at most config["max_warmup"] simulated seconds. Returns the state
    after the ego's insertion step (same dict as step()).
    """
    global _state
    if _state is not None:
        close()
    libsumo.start(["sumo", "-c", str(config["sumocfg"])])
    _state = _State(
        str(config["ego_id"]),
        bool(config["ego_external"]),
        bool(config["hold_traffic_speed"]),
        bool(config["traffic_lane_changes"]),
        [str(v) for v in config.get("fleet", [])],
        float(config.get("penetration", 0.0)),
        int(config.get("penetration_seed", 0)),
    )
    libsumo.simulationStep()
    ego = _state.ego_id
    begin = _simulation.getTime() - _state.step_length
    if ego not in _vehicle.getIDList():
        _warm_up(ego, begin, float(config["max_warmup"]))
    _state.speed_factor = _vehicle.getSpeedFactor(ego)
    snapshot = _snapshot()
    snapshot["route"] = _route_geometry(ego)
    if _state.ego_external:
        _vehicle.setSpeedMode(ego, 0)
        _vehicle.setLaneChangeMode(ego, 0)
        # SUMO warns at every step in which a moved vehicle is faster than its desired
        # maximum (the route's desiredMaxSpeed, e.g. the Table II speed, times speedFactor).
        # The controller owns the ego's speed: leave only the vType's physical maximum.
        _vehicle.setSpeedFactor(ego, _EXTERNAL_SPEED_FACTOR)
        _state.speed_factor_raised = True
    return snapshot


def _warm_up(ego, begin, max_warmup):
    """Step SUMO (driving every vehicle) until `ego` departs; BridgeError if it has not
    departed `max_warmup` s after `begin`, or cannot depart any more (SUMO expects no
    further vehicle)."""
    present = sorted(_vehicle.getIDList())
    while True:
        now = _simulation.getTime() - _state.step_length
        waited = now - begin
        if _simulation.getMinExpectedNumber() == 0 or waited >= max_warmup:
            shown = ", ".join(present[:10]) + (" ..." if len(present) > 10 else "")
            why = (
                "SUMO expects no further vehicle"
                if _simulation.getMinExpectedNumber() == 0
                else "the warm-up limit cosim.max_warmup is %g s" % max_warmup
            )
            close()
            raise BridgeError(
                "unknown ego id %r: no such vehicle had departed %.2f s after the begin "
                "(%g s), and %s; check its id and its depart time (vehicles present at "
                "the begin: %s)" % (ego, waited, begin, why, shown or "none")
            )
        libsumo.simulationStep()
        if ego in _simulation.getDepartedIDList():
            return


def step(cmd, fleet_cmds=()):
    """Apply the ego's and the fleet's commands, advance SUMO by one step, and return the
    new state.

    cmd is None (SUMO drives the ego, or the ego is not commanded this step) or a tuple
    (x_front, y_front, angle_deg, speed) in SUMO's frame; fleet_cmds a list of
    (vehicle_id, x_front, y_front, angle_deg, speed) for the fleet egos lcsim moves this
    step. A pose is applied with moveToXY(keepRoute=2), which places the vehicle exactly;
    the speed is set too so that SUMO (and the other vehicles' car-following) see it.
    """
    if _state is None:
        raise BridgeError("step() before start()")
    if cmd is not None and not _state.ego_gone:
        x, y, angle, speed = cmd
        _place(_state.ego_id, x, y, angle, speed)
    for vid, x, y, angle, speed in fleet_cmds:
        _place(vid, x, y, angle, speed)
    libsumo.simulationStep()
    return _snapshot()


def _place(vid, x, y, angle, speed):
    _vehicle.setSpeed(vid, speed)
    try:
        _vehicle.moveToXY(vid, "", -1, x, y, angle, 2)
    except libsumo.TraCIException as e:
        raise BridgeError(
            "cannot place %s %r at front bumper (%.2f, %.2f), angle %.1f deg: the pose "
            "is not on any lane of the network (SUMO: %s)"
            % ("the ego" if vid == _state.ego_id else "fleet ego", vid, x, y, angle, e)
        ) from None


def close():
    """Close the simulation; SUMO writes and closes its outputs (fcd.xml) here."""
    global _state
    _state = None
    try:
        libsumo.close()
    except Exception:  # already closed, or start() failed half-way
        pass


def bare_step_timing(steps):
    """Median wall time (s) of `steps` bare simulationStep() calls, for the benchmark."""
    import time

    times = []
    for _ in range(int(steps)):
        t0 = time.perf_counter()
        libsumo.simulationStep()
        times.append(time.perf_counter() - t0)
    times.sort()
    return times[len(times) // 2]


def _param(vid, key):
    """The vehicle's own param `key`, else its vType's ("" if neither has it)."""
    return _vehicle.getParameter(vid, key) or libsumo.vehicletype.getParameter(
        _vehicle.getTypeID(vid), key
    )


def _fleet_controller(vid):
    """None if `vid` is not a fleet ego; else the controller its _CONTROLLER_PARAM names
    ("" for the run's own)."""
    st = _state
    if vid == st.ego_id:
        return None
    marked = _param(vid, _CONTROLLER_PARAM)
    if marked:
        return marked
    if vid in st.named:
        return ""
    if st.share > 0.0 and random.Random("%d:%s" % (st.seed, vid)).random() < st.share:
        return ""
    return None


def _on_departed(vid):
    """Read the static data of a newly inserted vehicle, subscribe to its state, and hold
    its speed or lane if asked.

    (New vehicles are found by their absence from the cache rather than with
    getDepartedIDList(), which costs about 7 us per step even when empty.)
    """
    st = _state
    dims = (_vehicle.getLength(vid), _vehicle.getWidth(vid))
    st.dims[vid] = dims
    controller = _fleet_controller(vid)
    if controller is not None:
        st.fleet.add(vid)
    driven = vid == st.ego_id or controller is not None
    _vehicle.subscribe(vid, _EGO_VARS if driven else _VARS)
    if controller is not None:
        # A fleet ego is taken over as it departs, as the ego is (see start()); one
        # marked with a controller is lcsim's whoever drives the ego.
        st.fleet_speed_factor[vid] = _vehicle.getSpeedFactor(vid)
        if st.ego_external or controller:
            _vehicle.setSpeedMode(vid, 0)
            _vehicle.setLaneChangeMode(vid, 0)
            _vehicle.setSpeedFactor(vid, _EXTERNAL_SPEED_FACTOR)
            st.fleet_external.add(vid)
        marks = tuple(_param(vid, key) for key in _DRIVER_PARAMS)
        st.joined.append((vid, marks, _route_geometry(vid)))
    elif vid != st.ego_id:
        if st.hold_traffic_speed:
            _vehicle.setSpeedMode(vid, 0)
            _vehicle.setSpeed(vid, _vehicle.getSpeed(vid))
        if not st.traffic_lane_changes:
            _vehicle.setLaneChangeMode(vid, 0)
    return dims


def _route_geometry(ego):
    """The lanes of every edge of the ego's route, in route order: a list of
    (edge_id, [(lane_id, index, width, [(x, y), ...], [next_index, ...], off_route,
    speed_limit), ...])
    with SUMO's lane centre shapes in network coordinates and, per lane, the indices of the
    lanes of the route's next edge that SUMO connects it to (empty on the last edge, and for
    a lane that does not lead on along the route, such as an acceleration lane), and whether
    it is connected onward only to edges off the route (a diverge's other branch). lcsim builds its road
    frame from them (src/road.rs, src/sumo/sumo_world.rs)."""
    route = list(_vehicle.getRoute(ego))
    edges = []
    for k, edge in enumerate(route):
        following = route[k + 1] if k + 1 < len(route) else None
        lanes = []
        for index in range(libsumo.edge.getLaneNumber(edge)):
            lane = "%s_%d" % (edge, index)
            shape = [(float(x), float(y)) for x, y in libsumo.lane.getShape(lane)]
            links = []
            elsewhere = False
            if following is not None:
                for link in libsumo.lane.getLinks(lane):
                    # a lane id is always "<edge id>_<index>", and edge ids may hold "_"
                    to_edge, _, to_index = link[0].rpartition("_")
                    if to_edge == following:
                        links.append(int(to_index))
                    else:
                        elsewhere = True
            off_route = elsewhere and not links
            lanes.append(
                (
                    lane,
                    index,
                    float(libsumo.lane.getWidth(lane)),
                    shape,
                    sorted(links),
                    off_route,
                    float(libsumo.lane.getMaxSpeed(lane)),
                )
            )
        edges.append((edge, lanes))
    return edges


def _lane_width(lane_id):
    width = _state.lane_width.get(lane_id)
    if width is None:
        width = libsumo.lane.getWidth(lane_id)
        _state.lane_width[lane_id] = width
    return width


def _desired_speed(vid, lane_id):
    """The speed the driver of `vid` (the ego or a fleet ego) wants on lane `lane_id` (m/s),
    as SUMO computes it for the vehicle: min(type maxSpeed, speedFactor * min(lane speed
    limit, desiredMaxSpeed)) (vehicle.getAllowedSpeed, checked against those attributes by
    tests/journeys.rs).

    An external ego's speed factor is raised (start()), so SUMO's value is read with the
    vehicle's own factor restored for the call, once per vehicle and lane."""
    st = _state
    v = st.desired_by_lane.get((vid, lane_id))
    if v is None:
        if vid == st.ego_id:
            own, raised = st.speed_factor, st.speed_factor_raised
        else:
            own, raised = st.fleet_speed_factor.get(vid), vid in st.fleet_external
        if raised:
            _vehicle.setSpeedFactor(vid, own)
        v = float(_vehicle.getAllowedSpeed(vid))
        if raised:
            _vehicle.setSpeedFactor(vid, _EXTERNAL_SPEED_FACTOR)
        st.desired_by_lane[(vid, lane_id)] = v
    return v


def _snapshot():
    st = _state
    ego_id = st.ego_id
    results = _vehicle.getAllSubscriptionResults()
    vehicles = []
    ego = None
    fleet = []
    for vid in _vehicle.getIDList():
        r = results.get(vid)
        if r is None:
            # inserted during this step: its subscription answers from the next step on
            length, width = _on_departed(vid)
            driven = vid == ego_id or vid in st.fleet
            x, y = _vehicle.getPosition(vid)
            angle = _vehicle.getAngle(vid)
            speed = _vehicle.getSpeed(vid)
            lane = _vehicle.getLaneIndex(vid)
            if driven:
                lane_id = _vehicle.getLaneID(vid)
                lateral = _vehicle.getLateralLanePosition(vid)
        else:
            driven = vid == ego_id or vid in st.fleet
            length, width = st.dims[vid]
            x, y = r[_POS]
            angle = r[_ANGLE]
            speed = r[_SPEED]
            lane = r[_LANE]
            if driven:
                lane_id = r[_LANE_ID]
                lateral = r[_LAT]
        vehicles.append((vid, x, y, angle, speed, lane, length, width))
        if driven:
            if not lane_id:
                # keepRoute=2 lets moveToXY put a vehicle anywhere, also off the road.
                raise BridgeError(
                    "%s is not on any lane: it was placed off the road, with its front "
                    "bumper at (%.2f, %.2f)"
                    % ("the ego" if vid == ego_id else "fleet ego %r" % vid, x, y)
                )
            seen = (lane_id, _lane_width(lane_id), lateral, _desired_speed(vid, lane_id))
            if vid == ego_id:
                ego = seen
            else:
                fleet.append((vid,) + seen)
    if ego is None:
        st.ego_gone = True
    collisions = [
        (c.collider, c.victim, c.type, c.colliderSpeed, c.victimSpeed, c.pos)
        for c in _simulation.getCollisions()
    ]
    joined, st.joined = st.joined, []
    # The state after a step is that of the step's start time plus one step: SUMO's clock
    # (getTime) already points at the next step. We label it as SUMO's outputs (FCD) do, so
    # the insertion state of a vehicle departing at t = 0 is at t = 0.
    return {
        "time": _simulation.getTime() - st.step_length,
        "vehicles": vehicles,
        "ego": ego,
        "fleet": fleet,
        "joined": joined,
        "collisions": collisions,
    }
