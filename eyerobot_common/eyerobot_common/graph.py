"""The node graph's contract: every topic and service with its type and QoS, in one table.

Every node, tool, test and benchmark takes its names and QoS from here; nothing
else writes a topic name. `docs/architecture.md` shows this table (a test checks
that the two agree). Names are absolute (under NAMESPACE, or `/clock`).

    from eyerobot_common import graph
    node.create_publisher(JointState, graph.SERVO_JP.name, graph.qos(graph.SERVO_JP))
"""

from dataclasses import dataclass

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

NAMESPACE = '/eyerobot'

# Frame ids (REP 103).
BASE_FRAME = 'base'  # DH frame 0, the simulator's world frame
TIP_FRAME = 'tip'    # DH frame 6, the needle tip, z along the needle


# The graph's nodes, by their names under NAMESPACE (a node's full name: node_name()).
NODES = ('sim', 'planner', 'delta', 'controller', 'viz', 'recorder', 'foxglove_bridge',
         'panel')


def node_name(name: str) -> str:
    """The full name of one of NODES: '/eyerobot/controller'."""
    return f'{NAMESPACE}/{name}'


def _absolute(name: str) -> str:
    return name if name.startswith('/') else f'{NAMESPACE}/{name}'


@dataclass(frozen=True)
class TopicSpec:
    """A topic: absolute name, message type, QoS (always reliable), who talks on it."""

    name: str
    type: str                      # 'pkg/msg/Type'
    publisher: str                 # node (or tool) that publishes it
    meaning: str
    depth: int = 10                # keep-last history depth
    transient_local: bool = False  # late joiners get the last `depth` messages

    @property
    def relative_name(self) -> str:
        """The name relative to NAMESPACE (as the docs write it)."""
        prefix = NAMESPACE + '/'
        return self.name[len(prefix):] if self.name.startswith(prefix) else self.name


@dataclass(frozen=True)
class ServiceSpec:
    """A service: absolute name, service type, the node that serves it."""

    name: str
    type: str                      # 'pkg/srv/Type'
    server: str
    meaning: str

    @property
    def relative_name(self) -> str:
        return self.name[len(NAMESPACE) + 1:]


def _topic(name, type_, publisher, meaning, **qos) -> TopicSpec:
    return TopicSpec(_absolute(name), type_, publisher, meaning, **qos)


def _service(name, type_, server, meaning) -> ServiceSpec:
    return ServiceSpec(_absolute(name), type_, server, meaning)


# The streams that carry a message every control period keep their last STREAM_DEPTH:
# a reliable writer can resend only what its history still holds, and a reader the
# machine stalls for a moment (the recorder, a view) must still get every message.
# 1000 is 0.8 s at 1,250 periods/s; the cost is the writer's memory (~200 kB a topic).
# The views' streams too (/joint_states, /tf). Why not the default 10:
# docs/architecture.md, "The node graph".
STREAM_DEPTH = 1000

# Commands, the handshake and plans are reliable; the plan is transient local.
PATH_SAMPLE = _topic('path_sample', 'eyerobot_msgs/msg/PathSample', 'planner',
                     'sample `index` of `count`, position in base (answers a request)')
PLANNED_PATH = _topic('planned_path', 'nav_msgs/msg/Path', 'planner',
                      'the whole plan, for plots and tools', depth=1, transient_local=True)
MANUAL_DELTA = _topic('manual_delta', 'eyerobot_msgs/msg/TaskDelta', 'eyerobot-jog',
                      'a manual incremental move')
DELTA = _topic('delta', 'eyerobot_msgs/msg/TaskDelta', 'delta',
               'change of the tip target in base, with the sample index')
# The delta node's sources (its `source` parameter, the values of delta/source): deltas
# from the planner's path samples, or the operator's manual moves passed through.
PLANNER_SOURCE, MANUAL_SOURCE = 'planner', 'manual'
DELTA_SOURCES = (PLANNER_SOURCE, MANUAL_SOURCE)
DELTA_SOURCE = _topic('delta/source', 'std_msgs/msg/String', 'delta',
                      "the delta node's source: 'planner' (path samples pass) or 'manual' "
                      '(manual moves pass)', depth=1, transient_local=True)
SERVO_JP = _topic('actuators/servo_jp', 'sensor_msgs/msg/JointState', 'controller',
                  'all six actuator set-points in one message', depth=STREAM_DEPTH)
MEASURED_JS = _topic('actuators/measured_js', 'sensor_msgs/msg/JointState', 'sim',
                     'measured actuator positions (sensor model applied)', depth=STREAM_DEPTH)
MEASURED_CP = _topic('measured_cp', 'geometry_msgs/msg/PoseStamped', 'controller',
                     'tip pose from FK of the measured joints (a late joiner, the keyboard '
                     "jog's needle frame, gets the last ones)", transient_local=True,
                     depth=STREAM_DEPTH)
SETPOINT_CP = _topic('setpoint_cp', 'geometry_msgs/msg/PoseStamped', 'controller',
                     'tip set-point', depth=STREAM_DEPTH)
REQUEST_NEXT_SAMPLE = _topic('request_next_sample', 'eyerobot_msgs/msg/SampleRequest',
                             'controller', 'the index the controller wants next')
CONTROLLER_STATUS = _topic('controller/status', 'eyerobot_msgs/msg/ControllerStatus',
                           'controller', 'state, mode, index, tip and RCM error, last event')
SIM_TIP_POSE = _topic('sim/tip_pose', 'geometry_msgs/msg/PoseStamped', 'sim',
                      'ground truth, for evaluation only; the controller never reads it',
                      depth=STREAM_DEPTH)
SIM_STATUS = _topic('sim/status', 'diagnostic_msgs/msg/DiagnosticStatus', 'sim',
                    'command counters, contacts, stalls and slips, once a second')
SIM_TROCAR_FORCE = _topic('sim/trocar_force', 'geometry_msgs/msg/WrenchStamped', 'sim',
                          "the needle's force on the trocar (sclera) at the RCM, in base [N]",
                          depth=STREAM_DEPTH)
SIM_TIP_FORCE = _topic('sim/tip_force', 'geometry_msgs/msg/WrenchStamped', 'sim',
                       "the retina's force on the needle's tip (the force-sensing tool's tip "
                       'reading), in base [N]; zero without a touch', depth=STREAM_DEPTH)
SIM_TIP_DEFLECTION = _topic('sim/tip_deflection', 'geometry_msgs/msg/Vector3Stamped', 'sim',
                            "ground truth: the bent needle's tip minus the rigid one, base [m]",
                            depth=STREAM_DEPTH)
CLOCK = _topic('/clock', 'rosgraph_msgs/msg/Clock', 'sim',
               'sim time, in lockstep (one tick per control period)', depth=STREAM_DEPTH)
# What a 3D view (Foxglove, RViz) needs, under the names and QoS of the ROS conventions
# (robot_state_publisher's, tf2's), outside NAMESPACE.
JOINT_STATES = _topic('/joint_states', 'sensor_msgs/msg/JointState', 'sim',
                      "ground truth joints with the URDF's names (q0..q5), every "
                      '`joint_states_every` control periods', depth=STREAM_DEPTH)
ROBOT_DESCRIPTION = _topic('/robot_description', 'std_msgs/msg/String', 'viz',
                           "the robot's URDF", depth=1, transient_local=True)
TF = _topic('/tf', 'tf2_msgs/msg/TFMessage', 'viz',
            "the moving links' transforms, from joint_states", depth=STREAM_DEPTH)
TF_STATIC = _topic('/tf_static', 'tf2_msgs/msg/TFMessage', 'viz',
                   "the fixed links' transforms (the tip)", depth=1, transient_local=True)
VIZ_SCENE = _topic('viz/scene', 'visualization_msgs/msg/MarkerArray', 'viz',
                   'eye, retina, trocar, RCM point and planned path, in base [m]', depth=1,
                   transient_local=True)
VIZ_TRACED_PATH = _topic('viz/traced_path', 'visualization_msgs/msg/MarkerArray', 'viz',
                         "the tip's path so far, in base [m]", depth=1, transient_local=True)

RUN = _topic('run', 'std_msgs/msg/String', 'every node',
             "each node of a run: its run_id, name, process and host (JSON); another "
             'run_id is another graph on the domain (eyerobot_common.runs)', depth=100,
             transient_local=True)

TOPICS = (PATH_SAMPLE, PLANNED_PATH, MANUAL_DELTA, DELTA, DELTA_SOURCE, SERVO_JP, MEASURED_JS,
          MEASURED_CP, SETPOINT_CP, REQUEST_NEXT_SAMPLE, CONTROLLER_STATUS, SIM_TIP_POSE,
          SIM_STATUS, SIM_TROCAR_FORCE, SIM_TIP_FORCE, SIM_TIP_DEFLECTION, CLOCK, JOINT_STATES,
          ROBOT_DESCRIPTION, TF, TF_STATIC, VIZ_SCENE, VIZ_TRACED_PATH, RUN)
# The topics a client of the Foxglove bridge may publish on: the operator's manual moves
# (every other command goes through the controller's services).
CLIENT_PUBLISHABLE = (MANUAL_DELTA,)
# The topics of the table outside NAMESPACE (the recorder records them too).
GLOBAL_TOPICS = tuple(t for t in TOPICS if not t.name.startswith(NAMESPACE + '/'))

START_PATH = _service('start_path', 'eyerobot_msgs/srv/StartPath', 'planner',
                      'plan and serve another shape')
ENTER_EYE = _service('enter_eye', 'eyerobot_msgs/srv/EnterEye', 'controller',
                     'enter through the trocar (align, translate, insert), then trace')
TRACE = _service('trace', 'std_srvs/srv/Trigger', 'controller',
                 "trace the planner's path from sample 0")
HOLD = _service('hold', 'std_srvs/srv/Trigger', 'controller',
                'hold the set-point: the task waits until resume')
RESUME = _service('resume', 'std_srvs/srv/Trigger', 'controller',
                  'go on after a hold; after a fault: IDLE where the robot is')
STOP = _service('stop', 'std_srvs/srv/Trigger', 'controller',
                'drop the task and hold: nothing moves until resume')
RETRACT = _service('retract', 'std_srvs/srv/Trigger', 'controller',
                   'leave the eye: the entry in reverse (pivot onto the trocar axis, withdraw, '
                   'retract)')

# The bag player's (eyerobot-bag play): a playback is paused, resumed and stepped by these.
PLAYER_PAUSE = _service('player/pause', 'std_srvs/srv/Trigger', 'player',
                        "pause a bag's playback (eyerobot-bag play): the bag time stands")
PLAYER_RESUME = _service('player/resume', 'std_srvs/srv/Trigger', 'player',
                         'go on playing from the bag time where it stands')
PLAYER_STEP = _service('player/step', 'std_srvs/srv/Trigger', 'player',
                       'while paused: publish the next message (refused while playing)')

SERVICES = (START_PATH, ENTER_EYE, TRACE, HOLD, RESUME, STOP, RETRACT, PLAYER_PAUSE,
            PLAYER_RESUME, PLAYER_STEP)


def qos(spec: TopicSpec, depth: int | None = None) -> QoSProfile:
    """The QoS of a topic of the table; `depth` deepens the history of a subscriber
    that may fall behind (a watcher in a test), with the same policies."""
    return QoSProfile(depth=spec.depth if depth is None else depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local
                      else DurabilityPolicy.VOLATILE)


def matching_qos(publishers, depth: int) -> QoSProfile:
    """A subscriber's QoS that matches every publisher of a topic (their
    `TopicEndpointInfo`s): reliable and transient local only if all of them are."""
    reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                  for p in publishers)
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def in_graph(topic: str) -> bool:
    """A topic of the graph: under NAMESPACE, or one of the table's global ones."""
    return topic.startswith(NAMESPACE + '/') or topic in {t.name for t in GLOBAL_TOPICS}


def running_nodes(node) -> set[str]:
    """The full names of the nodes `node` sees now ('/eyerobot/controller', ...)."""
    return {f'{namespace.rstrip("/")}/{name}'
            for name, namespace in node.get_node_names_and_namespaces()}


def new_topics(node, known, wanted=in_graph):
    """(topic, type name, publishers) of each topic `node` sees that is `wanted`, not in
    `known`, of one type and with a publisher other than `node` itself (its offered QoS
    to match): what the recorder and the Foxglove bridge subscribe to as topics appear."""
    for topic, types in node.get_topic_names_and_types():
        if topic in known or not wanted(topic) or len(types) != 1:
            continue
        publishers = [p for p in node.get_publishers_info_by_topic(topic)
                      if (p.node_name, p.node_namespace) !=
                      (node.get_name(), node.get_namespace())]
        if publishers:
            yield topic, types[0], publishers


def qos_text(spec: TopicSpec) -> str:
    """The QoS as the docs write it: 'reliable, volatile, depth 10'."""
    durability = 'transient local' if spec.transient_local else 'volatile'
    return f'reliable, {durability}, depth {spec.depth}'
