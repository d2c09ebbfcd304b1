"""A `std_srvs/srv/Trigger` client on Cyclone DDS, as rclpy over
rmw_cyclonedds_cpp would call a service (`rq<service>Request` /
`rr<service>Reply`, the request header in the sample): the types and QoS
`tests/test_session_e2e.py` calls `~/reset` with, and the client of the site
agents (`link.agent.OpAgent.trigger`).
"""

import time
from dataclasses import dataclass

from cyclonedds.core import Policy
from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class TriggerRequest(IdlStruct, typename="std_srvs::srv::dds_::Trigger_Request_"):
    """std_srvs/Trigger request with rmw_cyclonedds_cpp's request header."""

    client_guid: t.uint64 = 0
    sequence: t.int64 = 0
    structure_needs_at_least_one_member: t.uint8 = 0


@dataclass
class TriggerResponse(IdlStruct, typename="std_srvs::srv::dds_::Trigger_Response_"):
    """std_srvs/Trigger response with rmw_cyclonedds_cpp's request header."""

    client_guid: t.uint64 = 0
    sequence: t.int64 = 0
    success: bool = False
    message: str = ""


def service_qos():
    """The QoS of ROS 2 services (reliable, volatile, depth 10)."""
    return Qos(Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)),
               Policy.Durability.Volatile, Policy.History.KeepLast(10),
               Policy.DataRepresentation(use_cdrv0_representation=True))


class TriggerClient:
    """A client of the Trigger service `service` (e.g. "/operator_node/reset") on
    the participant `dp`; its endpoints stay matched between calls."""

    def __init__(self, dp, service, guid=0x5E55_1011_2020_0002):
        if not service.startswith("/"):
            raise ValueError(f"a service name is absolute (/node/name), got {service!r}")
        qos = service_qos()
        self.service = service
        self.guid = guid
        self.sequence = 0
        self.writer = DataWriter(dp, Topic(dp, f"rq{service}Request", TriggerRequest, qos=qos),
                                 qos=qos)
        self.reader = DataReader(dp, Topic(dp, f"rr{service}Reply", TriggerResponse, qos=qos),
                                 qos=qos)

    def call(self, timeout=30.0):
        """(success, message); raises TimeoutError naming the service when no reply
        came within `timeout` s (a request sent before the server's reply writer
        matched is lost: it is sent again every 3 s)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.writer.get_matched_subscriptions() and self.reader.get_matched_publications():
                self.sequence += 1
                self.writer.write(TriggerRequest(client_guid=self.guid, sequence=self.sequence))
                until = min(deadline, time.monotonic() + 3.0)
                while time.monotonic() < until:
                    for r in self.reader.take(N=10):
                        # any of our requests: one answered late is not sent twice
                        if getattr(r, "client_guid", None) == self.guid:
                            return bool(r.success), str(r.message)
                    time.sleep(0.05)
            time.sleep(0.1)
        raise TimeoutError(f"no reply from {self.service} within {timeout} s")

    def call_once(self, timeout=600.0):
        """(success, message) of one request, sent once both endpoints have
        matched, waiting up to `timeout` s for its reply: for a service that
        answers when its work is done (`~/learn_bag`), where a repeated request
        would be a second call."""
        deadline = time.monotonic() + timeout
        while not (self.writer.get_matched_subscriptions()
                   and self.reader.get_matched_publications()):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{self.service} never matched within {timeout} s")
            time.sleep(0.05)
        self.sequence += 1
        self.writer.write(TriggerRequest(client_guid=self.guid, sequence=self.sequence))
        while time.monotonic() < deadline:
            for r in self.reader.take(N=10):
                # this request's: the server repeats each reply, so copies of
                # an earlier call's come too
                if (getattr(r, "client_guid", None) == self.guid
                        and r.sequence == self.sequence):
                    return bool(r.success), str(r.message)
            time.sleep(0.02)
        raise TimeoutError(f"no reply from {self.service} within {timeout} s")
