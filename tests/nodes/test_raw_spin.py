"""spin_draining with gather_s (the recorder's realtime loop): every message, in order."""

from __future__ import annotations

import threading

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from helpers import GIVE_UP_S, wait_until
from slidercrank_interface.raw_spin import spin_draining

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
TOPICS = ("/raw_spin_test/a", "/raw_spin_test/b")
COUNT = 300


def test_gathering_takes_every_message_of_every_topic_in_order_with_its_info(rclpy_context):
    sub_node = Node("drained", context=rclpy_context, start_parameter_services=False)
    pub_node = Node("feeder", context=rclpy_context, start_parameter_services=False)
    got: dict[str, list[tuple[float, int]]] = {t: [] for t in TOPICS}

    def callback(topic: str):  # (data, info): the loop passes the message info
        def on_message(data: bytes, info: dict) -> None:
            msg = deserialize_message(data, JointState)
            got[topic].append((msg.position[0], int(info["publication_sequence_number"])))

        return on_message

    for topic in TOPICS:
        sub_node.create_subscription(JointState, topic, callback(topic), QOS, raw=True)
    pubs = [pub_node.create_publisher(JointState, t, QOS) for t in TOPICS]
    wait_until(lambda: all(p.get_subscription_count() == 1 for p in pubs), GIVE_UP_S, what="match")
    stop = threading.Event()
    loop = threading.Thread(
        target=spin_draining, args=(sub_node, stop.is_set), kwargs={"gather_s": 0.01}
    )
    loop.start()
    try:
        for i in range(COUNT):
            for k, pub in enumerate(pubs):
                pub.publish(serialize_message(JointState(position=[float(i * 10 + k)])))
        wait_until(
            lambda: all(len(v) >= COUNT for v in got.values()), GIVE_UP_S, what="all messages"
        )
    finally:
        stop.set()
        loop.join(GIVE_UP_S)
        pub_node.destroy_node()
        sub_node.destroy_node()
    for k, topic in enumerate(TOPICS):
        assert got[topic] == [(float(i * 10 + k), i + 1) for i in range(COUNT)]
