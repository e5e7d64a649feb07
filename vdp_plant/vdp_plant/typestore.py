"""The rosbags typestore of the loop's messages: Jazzy's definitions of the types its topics
carry, parsed from the .msg files the ROS wheels ship; no rclpy here.

rosbags' own Jazzy store is a module of every type of ten distributions built on each
other, imported whole: ~150 ms of each recorder's, CLI's and analysis's start.  The loop's
eleven types (the topics' and what they contain) parse in ~40 ms, with the same field
definitions, and so the same schemas and type hashes in a bag (tests/unit/test_typestore.py
holds them equal).  A type not among them (a bag of someone else's) is looked up in the
whole Jazzy store, imported then, once.
"""

import sys
from pathlib import Path

from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from .topics import PROTOCOL_TOPIC_TYPES, TOPIC_TYPES

LOOP_TYPES = tuple(sorted(set(TOPIC_TYPES.values()) | set(PROTOCOL_TOPIC_TYPES.values())))
# Where the ROS wheels install their interface definitions: the environment's share folder.
SHARE = Path(sys.prefix, 'share')


class _FieldDefs(dict):
    """The store's field definitions, which take in the whole Jazzy store's on a miss."""

    def __init__(self, store):
        super().__init__()
        self.store, self.complete = store, False

    def complete_from_jazzy(self) -> bool:
        """Take in the types of Jazzy's store that are not here yet (once); whether it did."""
        if self.complete:
            return False
        self.complete = True
        jazzy = get_typestore(Stores.ROS2_JAZZY)
        for name in jazzy.fielddefs.keys() - dict.keys(self):
            self[name] = jazzy.fielddefs[name]
            self.store.types[name] = jazzy.types[name]
        return True

    def __missing__(self, name):
        if self.complete_from_jazzy() and dict.__contains__(self, name):
            return self[name]
        raise KeyError(name)

    def __contains__(self, name):
        return dict.__contains__(self, name) or (
            self.complete_from_jazzy() and dict.__contains__(self, name))


def message_definitions(msgtypes, share: Path = SHARE) -> dict:
    """Field definitions of `msgtypes` and every type their fields hold, from their .msg
    files under `share`."""
    found, todo = {}, list(msgtypes)
    while todo:
        name = todo.pop()
        if name in found:
            continue
        package, _, message = name.split('/')
        text = Path(share, package, 'msg', f'{message}.msg').read_text()
        found.update(get_types_from_msg(text, name))
        todo += [nested for _, node in found[name][1] for nested in _named_types(node)]
    return found


def _named_types(node):
    """The message types a field's type names (its own, or its elements')."""
    kind, detail = node
    if kind == Nodetype.NAME:
        return [detail]
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return _named_types(detail[0])
    return []


def loop_typestore() -> Typestore:
    """A store of the loop's types; the whole Jazzy store where their .msg files are not
    installed."""
    try:
        definitions = message_definitions(LOOP_TYPES, SHARE)
    except OSError:
        return get_typestore(Stores.ROS2_JAZZY)
    store = Typestore()
    store.fielddefs = _FieldDefs(store)
    store.register(definitions)
    return store
