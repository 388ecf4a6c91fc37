# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A Foxglove WebSocket client for the tests: what the Foxglove app would receive.

Speaks the protocol itself (subprotocol ``foxglove.sdk.v1``: JSON ``serverInfo`` and
``advertise``, ``subscribe``, binary message data of opcode 1) over the ``websockets`` package,
and decodes each message with the schema the server advertised: JSON checked against its JSON
schema, protobuf through a descriptor pool built from the advertised FileDescriptorSet.
"""

import base64
import json
import struct
import time

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 0x01
JSON_TYPES = {'number': (int, float), 'string': str, 'integer': int,
              'boolean': bool, 'object': dict, 'array': list}


class FoxgloveClient:
    """Connect, read the server's info and channels, subscribe, collect decoded messages."""

    def __init__(self, url, timeout=30.0):
        from websockets.sync.client import connect

        deadline = time.monotonic() + timeout
        while True:
            try:
                self._connection = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=5)
                self.ws = self._connection.__enter__()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        self.info = None
        self.channels = {}           # id -> the advertised channel
        self.decoders = {}
        self.messages = {}           # topic -> [(log time ns, decoded)]

    def read_advertisements(self, topics, timeout=20.0):
        """Read until serverInfo and every channel of ``topics`` are advertised."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.info is not None and set(topics) <= self.topics():
                return
            self._recv(deadline)
        raise AssertionError(f'advertised {sorted(self.topics())}, not all of {sorted(topics)}')

    def topics(self):
        """The advertised topics."""
        return {c['topic'] for c in self.channels.values()}

    def subscribe(self, topics):
        """Subscribe to the channels of ``topics`` (subscription id = channel id)."""
        subs = [{'id': cid, 'channelId': cid} for cid, c in self.channels.items()
                if c['topic'] in topics]
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def collect(self, seconds, until=None):
        """Receive for ``seconds`` (or until ``until(self)`` is true); return the messages."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not (until and until(self)):
            self._recv(deadline)
        return self.messages

    def close(self):
        """Close the connection."""
        self._connection.__exit__(None, None, None)

    def _recv(self, deadline):
        try:
            msg = self.ws.recv(timeout=max(0.05, deadline - time.monotonic()))
        except TimeoutError:
            return
        if isinstance(msg, str):
            doc = json.loads(msg)
            if doc['op'] == 'serverInfo':
                self.info = doc
            elif doc['op'] == 'advertise':
                for c in doc['channels']:
                    self.channels[c['id']] = c
                    self.decoders[c['id']] = decoder(c)
            elif doc['op'] == 'unadvertise':
                for cid in doc['channelIds']:
                    self.channels.pop(cid, None)
            return
        assert msg[0] == MESSAGE_DATA, f'unexpected binary opcode {msg[0]}'
        sub, log_time = struct.unpack_from('<IQ', msg, 1)
        channel = self.channels[sub]
        self.messages.setdefault(channel['topic'], []).append(
            (log_time, self.decoders[sub](msg[13:])))


def decoder(channel):
    """Return a function decoding a channel's payloads by its advertised schema."""
    if channel['encoding'] == 'json':
        schema = json.loads(channel['schema']) if channel.get('schema') else None

        def decode_json(data):
            doc = json.loads(data)
            if schema is not None:
                check_json(doc, schema)
            return doc
        return decode_json
    if channel['encoding'] == 'protobuf':
        from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

        files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel['schema']))
        pool = descriptor_pool.DescriptorPool()
        for f in files.file:
            pool.Add(f)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel['schemaName']))
        return cls.FromString
    raise AssertionError(f'unknown encoding {channel["encoding"]}')


def check_json(doc, schema):
    """Assert that a JSON message has the required properties of the types of its schema."""
    assert isinstance(doc, dict), doc
    for key in schema.get('required', []):
        assert key in doc, (key, doc)
    for key, prop in schema.get('properties', {}).items():
        if key in doc and 'type' in prop:
            assert isinstance(doc[key], JSON_TYPES[prop['type']]), (key, doc[key], prop)
