"""Crane control: IDA-PBC law and gain scheduling, feedforward, observer, controller.

* :mod:`.pbc` -- the IDA-PBC law of one axis (paper eqs. 13-23) and its linearisation,
* :mod:`.scheduling` -- gains scheduled over load mass and rope length,
* the remaining modules (feedforward, observer, controller) build the paper's Fig. 2 on
  top of them.

This file imports nothing, so loading one control module does not load the others.
"""
