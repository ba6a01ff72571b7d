"""Dynamixel Protocol 2.0 facts as data: control tables, units, error bits, the one packet codec.

Owns the X-series model table keyed by Model Number, with register blocks and what register
values mean (`table`), joint angle <-> tick and the other register units (`units`), the baud
rates a bus can use (`baud`) and the Protocol 2.0 codec: CRC-16, byte stuffing, instruction
and status packets, error bits (`codec`). Pure data and arithmetic: imports `armctl.errors`
at most (and numpy), never dynamixel-sdk, pyserial or anything of the arm, so the config
reader, the driver and the virtual bus can all share it.
"""
