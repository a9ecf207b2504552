"""fLink device access against the emulated register image: the layout, the register
encoding at hand-computed byte offsets, lookup by function and unique id, and the errors."""

import os
import struct
import sys

import pytest

from blockflow.io.flink import device as flink
from blockflow.io.flink.device import FlinkDevice, FlinkError, Function
from blockflow.sim.flink_emulator import FlinkEmulator, SubdeviceSpec

WORD = struct.Struct("=I")               # registers: 32 bit, the CPU's byte order


def word_at(path, position):
    with open(path, "rb") as handle:
        handle.seek(position)
        return WORD.unpack(handle.read(4))[0]


@pytest.fixture
def image(tmp_path):
    path = str(tmp_path / "flink0.img")
    with FlinkEmulator(path) as emulator:
        yield path, emulator


def test_enumerates_the_omnimobot_layout(image):
    path, _ = image
    device = FlinkDevice(path)
    assert device.emulated
    got = [(s.id, s.function, s.channels, s.unique_id, s.base, s.mem_size)
           for s in device.subdevices]
    # sizes: registers rounded up to a power of two (at least 64 bytes):
    #   info      0x20 + 4            =  36 ->  64
    #   PWM 12    0x24 + 4 * 2 * 12   = 132 -> 256
    #   counter 6 0x20 + 4 * 6        =  56 ->  64
    #   DIO 16    0x24 + 8 * 1 + 4 * 16 = 108 -> 128  (one direction and one value word)
    #   AIN 8     0x24 + 4 * 8        =  68 -> 128
    assert got == [(0, Function.INFO, 0, 0x00, 0, 64),
                   (1, Function.PWM, 12, 0x10, 64, 256),
                   (2, Function.COUNTER, 6, 0x20, 320, 64),
                   (3, Function.DIGITAL_IO, 16, 0x30, 384, 128),
                   (4, Function.ANALOG_INPUT, 8, 0x40, 512, 128)]


def test_type_word_packs_function_subfunction_version(tmp_path):
    path = str(tmp_path / "f.img")
    FlinkEmulator(path, [SubdeviceSpec(Function.COUNTER, 2, 7, sub_function=3,
                                       version=9)]).close()
    assert word_at(path, 0) == (0x06 << 16) | (3 << 8) | 9
    info = FlinkDevice(path).subdevices[0]
    assert (info.function, info.sub_function, info.version, info.unique_id) == (6, 3, 9, 7)


def test_register_offsets_are_flinklibs(image):
    """Write through a Subdevice, read the raw image at offsets computed by hand from
    flinklib's pwm.c / counter.c / dio.c / ain.c."""
    path, _ = image
    device = FlinkDevice(path)
    pwm = device.open_subdevice(device.find(Function.PWM))
    pwm.write(flink.pwm_period(11), 1234)         # 0x20 + 4 + 4 * 11 = 0x50
    pwm.write(flink.pwm_hightime(11, 12), 567)    # 0x20 + 4 + 4 * 12 + 4 * 11 = 0x80
    assert word_at(path, 64 + 0x50) == 1234
    assert word_at(path, 64 + 0x80) == 567
    counter = device.open_subdevice(device.find(Function.COUNTER))
    counter.write(flink.counter_count(5), 0xDEADBEEF)   # 0x20 + 4 * 5 = 0x34
    assert word_at(path, 320 + 0x34) == 0xDEADBEEF
    dio = device.open_subdevice(device.find(Function.DIGITAL_IO))
    dio.set_bits(flink.dio_direction(4), 1 << 4, 1 << 4)   # direction word at 0x24
    dio.set_bits(flink.dio_value(4, 16), 1 << 4, 1 << 4)    # value word at 0x24 + 4 = 0x28
    assert word_at(path, 384 + 0x24) == 0x10
    assert word_at(path, 384 + 0x28) == 0x10
    ain = device.open_subdevice(device.find(Function.ANALOG_INPUT))
    assert ain.read(flink.AIN_RESOLUTION) == 4096           # 0x20
    assert flink.ain_value(3) == 0x24 + 12
    for sub in (pwm, counter, dio, ain):
        sub.close()


def test_dio_words_for_more_than_32_channels():
    # 40 channels: two words each of direction and value (dio.c)
    assert flink.dio_words(40) == 2
    assert flink.dio_direction(35) == 0x24 + 4
    assert flink.dio_value(3, 40) == 0x24 + 8
    assert flink.dio_value(35, 40) == 0x24 + 12
    assert flink.dio_bit(35) == 1 << 3
    assert flink.dio_debounce(0, 40) == 0x24 + 16


def test_read_write_round_trip_and_modulo(image):
    path, _ = image
    device = FlinkDevice(path)
    sub = device.open_subdevice(device.find(Function.COUNTER))
    sub.write(flink.counter_count(0), -1)                  # two's complement in 32 bit
    assert sub.read(flink.counter_count(0)) == 0xFFFFFFFF
    assert sub.set_bits(flink.counter_count(1), 0xF0, 0x50) == 0x50
    sub.close()


def test_find_by_unique_id_and_index(tmp_path):
    path = str(tmp_path / "two.img")
    FlinkEmulator(path, [SubdeviceSpec(Function.COUNTER, 4, 0xA1),
                         SubdeviceSpec(Function.COUNTER, 2, 0xB2)]).close()
    device = FlinkDevice(path)
    assert device.find(Function.COUNTER, unique_id=0xB2).id == 1
    assert device.find(Function.COUNTER, index=1).unique_id == 0xB2
    assert device.find(Function.COUNTER).unique_id == 0xA1


def test_missing_device_is_a_clear_error(tmp_path):
    path = str(tmp_path / "flink0")
    with pytest.raises(FlinkError, match=f"^fLink device {path} not found: "
                                         f"No such file or directory$"):
        FlinkDevice(path)


def test_lookup_errors_say_what_is_there(image):
    path, _ = image
    device = FlinkDevice(path)
    with pytest.raises(FlinkError, match=r"no subdevice with unique id 0x99 \(it has: #0 info"):
        device.find(Function.PWM, unique_id=0x99)
    with pytest.raises(FlinkError, match="unique id 0x20 is a counter, not a PWM subdevice"):
        device.find(Function.PWM, unique_id=0x20)
    with pytest.raises(FlinkError, match="PWM subdevice number 1 asked, it has 1"):
        device.find(Function.PWM, index=1)
    with pytest.raises(FlinkError, match=r"counter subdevice #2 has 6 channels \(0..5\); "
                                         r"channel 6, 9 asked"):
        device.find(Function.COUNTER, channels=[0, 6, 9])


def test_access_outside_the_subdevice_is_refused(image):
    path, _ = image
    device = FlinkDevice(path)
    sub = device.open_subdevice(device.find(Function.COUNTER))    # 64 bytes
    with pytest.raises(FlinkError, match="offset 0x40 is outside #2 counter"):
        sub.read(0x40)
    with pytest.raises(FlinkError, match="offset 0x3d is outside"):
        sub.write(0x3D, 1)
    sub.close()


def test_truncated_image_is_reported(tmp_path):
    path = str(tmp_path / "short.img")
    FlinkEmulator(path).close()
    os.truncate(path, 300)                  # the PWM subdevice (64..320) is cut off
    with pytest.raises(FlinkError, match="subdevice #1 at 0x40 claims 256 bytes, past the end"):
        FlinkDevice(path)


def test_a_character_device_goes_through_the_driver_ioctl():
    """/dev/null is a character device but no fLink driver: the real READ_NOF_SUBDEVICES
    ioctl is issued and its failure reported."""
    if not os.path.exists("/dev/null") or sys.platform != "linux":
        pytest.skip("needs Linux /dev/null")
    with pytest.raises(FlinkError, match=r"^fLink device /dev/null: reading the number of "
                                         r"subdevices failed: .*\(is it an fLink device\?\)$"):
        FlinkDevice("/dev/null")


def test_neither_device_nor_file(tmp_path):
    with pytest.raises(FlinkError, match="neither a character device nor a register image"):
        FlinkDevice(str(tmp_path))


def test_emulate_flink_writes_an_image_but_never_over_another_file(tmp_path, capsys):
    """`blockflow emulate flink victim.yaml` replaced a graph file by a register image."""
    from blockflow.cli import main

    victim = tmp_path / "victim.yaml"
    victim.write_text("blockflow: 1\n")
    assert main(["emulate", "flink", str(victim)]) == 1
    assert victim.read_text() == "blockflow: 1\n"
    assert f"{victim} exists and is not a register image of the emulator: not overwritten" \
        in capsys.readouterr().err
    image = tmp_path / "flink0.img"
    assert main(["emulate", "flink", str(image)]) == 0
    assert "#1 PWM (12 channels, unique id 0x10)" in capsys.readouterr().out
    fresh = image.read_bytes()
    with open(image, "r+b") as handle:          # a run wrote its registers: still the image
        handle.seek(0x40 + flink.FUNCTION_OFFSET + 4)
        handle.write(b"\x01\x02\x03\x04")
    assert main(["emulate", "flink", str(image)]) == 0       # written afresh
    assert image.read_bytes() == fresh
    image.write_bytes(fresh + b"\0")            # another size: not the emulator's image
    assert main(["emulate", "flink", str(image)]) == 1
    assert main(["emulate", "flink", str(tmp_path / "nonexist" / "x.img")]) == 1
    assert "cannot write" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:    # a usage error: invalid input, as everywhere
        main(["emulate", "flink"])
    assert exit_.value.code == 1
