"""Dynamixel X-series servos through dynamixel-sdk: the driver behind `DynamixelBackend`.

Owns the work-arounds for the SDK's defects (`sdk_fixes`), SDK results turned into messages
with the fix (`messages`), one serial port with retries (`bus`) and the backend (`backend`).
The only place that imports dynamixel-sdk and pyserial.
"""
