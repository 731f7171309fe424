"""The control tables as data: every model's items are well formed and agree where they must."""

import pytest

from twin.hardware.dxl import control_table as ct


@pytest.mark.parametrize("spec", list(ct.MODELS.values()), ids=list(ct.MODELS))
def test_items_are_well_formed(spec):
    items = sorted(spec.items, key=lambda f: f.address)
    for a, b in zip(items, items[1:], strict=False):
        assert a.end <= b.address, f"{spec.name}: {a.name} overlaps {b.name}"
    for f in items:
        assert f.size in (1, 2, 4) and f.end <= spec.table_size
        assert f.access in ("R", "RW")
        if f.writable:
            assert f.in_range(f.default), f"{spec.name}: {f.name} default {f.default} out of range"
    assert spec.item("Model Number").default == spec.model_number
    assert spec.default_table()[:2] == spec.model_number.to_bytes(2, "little")
    assert spec.baud_rates[1] == ct.FACTORY_BAUDRATE
    assert spec.item("Baud Rate").hi == max(spec.baud_rates)
    m = spec.motor
    assert m.stall_torque_nm > 0 and m.stall_current_a > 0 and m.no_load_rpm > 0
    assert m.gear_ratio > 1


def test_models_are_found_by_name_and_number():
    assert len(ct.MODEL_NAMES) == len(ct.MODELS)  # model numbers are unique
    assert ct.model_spec("xm430-w350") is ct.XM430_W350
    assert ct.model_spec(1200).name == "XL330-M288"
    assert ct.model_name(1190) == "XL330-M077" and ct.model_name(7) == "unknown model"
    with pytest.raises(ct.ControlTableError, match="unknown servo model 'AX-12A'"):
        ct.model_spec("AX-12A")
    with pytest.raises(ct.ControlTableError, match="XL430-W250 has no control-table item"):
        ct.XL430_W250.item("Goal Current")


def test_one_baud_list():
    assert ct.BAUD_RATES == (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000,
                             4_500_000)  # fmt: skip
    assert ct.common_baud_rates(["XM430-W350", "XL330-M288"])[-1] == 4_000_000
    assert ct.XM430_W350.baud_code(4_500_000) == 7
    with pytest.raises(ct.ControlTableError, match="XL330-M288 does not support 4500000 baud"):
        ct.XL330_M288.baud_code(4_500_000)


def test_tables_differ_where_the_emanual_says():
    def defaults(model, *names):
        spec = ct.model_spec(model)
        return tuple(spec.item(n).default for n in names)

    gains = ("Velocity I Gain", "Velocity P Gain", "Position D Gain", "Position P Gain")
    assert defaults("XM430-W350", *gains) == (1920, 100, 0, 800)
    assert defaults("XL430-W250", *gains) == (1000, 100, 4000, 640)
    assert defaults("XL330-M288", *gains) == (1600, 180, 0, 400)
    assert defaults("XH430-W350", *gains) == (1920, 100, 0, 900)
    assert defaults("XL330-M288", "Shutdown", "PWM Slope") == (53, 140)
    assert defaults("XL430-W250", "Startup Configuration") == (0,)
    assert ct.XL430_W250.item("Drive Mode").hi == 13 and ct.XL330_M288.item("Drive Mode").hi == 5
    assert defaults("XH430-W350", "Current Limit", "Velocity Limit") == (648, 130)
    assert defaults("XM540-W270", "Current Limit", "Velocity Limit") == (2047, 128)
    assert ct.XM430_W350.item("Indirect Data 56").address == 661
    assert ct.XL330_M288.item("Indirect Address 20").default == 227
    assert not ct.XL330_M288.has("Indirect Data 21")
    assert ct.MODELS["XM540-W270"].has("External Port Mode 1")


def test_fast_sync_read_by_model_and_firmware():
    assert ct.model_spec("XM430-W350").has_fast_sync_read(45)
    assert not ct.model_spec("XM430-W350").has_fast_sync_read(44)
    assert not ct.model_spec("XL330-M288").has_fast_sync_read(45)
    assert ct.model_spec("XL330-M288").has_fast_sync_read(46)
    assert not ct.model_spec("2XL430-W250").has_fast_sync_read(46)  # never, says the e-Manual
