"""Dynamixel Protocol 2.0 facts as data: control tables, units, error bits, the one packet codec.

Owns the X-series model table keyed by Model Number (`table`), joint angle <-> tick and other
unit conversions (`units`) and the Protocol 2.0 codec: CRC-16, byte stuffing, instruction and
status packets (`codec`). Pure data and arithmetic: imports `armctl.errors` at most, never
dynamixel-sdk, pyserial or anything of the arm, so the config reader, the driver and the
virtual bus can all share it.
"""
