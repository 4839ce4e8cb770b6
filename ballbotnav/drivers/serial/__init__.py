"""The serial link to a robot: frames, messages, the protocol and the serial driver."""
