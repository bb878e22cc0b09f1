"""The outputs an FMU hands out without computing them again are the ones it would compute.

Once running, the runtime (models/runtime) computes the outputs again only for
a variable that needs it: setting an input outdates the outputs that declare a
dependency on it (`depends` in variables.toml, ModelStructure/Outputs in the
description), and a step computes only what its state_outputs hook writes.
Here, for every FMU, each output read that way is compared, bit for bit, with
the same output computed afresh (after an FMU state round trip, which outdates
every output): a `depends` list that misses an input, or a state_outputs hook
that misses an output, fails.
"""

from __future__ import annotations

import struct

import pytest

from conftest import MODEL_NAMES, Instance

H = 1e-3


def bits(values) -> list[bytes]:
    return [struct.pack("<d", v) for v in values]


def afresh(inst: Instance, vrs: list[int]) -> list[bytes]:
    """The outputs computed again from the instance's state, which is left as it was."""
    state = inst.slave.getFMUstate()
    inst.slave.setFMUstate(state)
    inst.slave.freeFMUstate(state)
    return bits(inst.slave.getReal(vrs))


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_outputs_read_without_computing_them_again_are_the_computed_ones(unpack, model):
    folder, md = unpack(model)
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    vrs = [v.valueReference for v in outputs]
    inst = Instance(folder, md, name="dependencies")
    try:
        inst.initialize(stop=1.0)
        for k in range(3):
            inst.slave.doStep(k * H, H)
            # one at a time, in table order: those of the state_outputs hook come from it alone
            one_by_one = [bits(inst.slave.getReal([vr]))[0] for vr in vrs]
            assert one_by_one == afresh(inst, vrs), f"{model}: after step {k}"
            for u in inputs:
                before = inst.slave.getReal([u.valueReference])[0]
                inst.slave.setReal([u.valueReference], [before + 0.01 * (1.0 + abs(before))])
                read = [bits(inst.slave.getReal([vr]))[0] for vr in vrs]
                fresh = afresh(inst, vrs)
                wrong = [o.name for o, a, b in zip(outputs, read, fresh) if a != b]
                assert not wrong, f"{model}: after setting '{u.name}', {wrong} were not computed again"
                inst.slave.setReal([u.valueReference], [before])
    finally:
        inst.free()
