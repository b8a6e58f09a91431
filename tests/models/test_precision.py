"""Precision: bfloat16 autocast where the hardware has it, a clear refusal where it has not."""
import pytest
import torch

from visuotactile.errors import InputError
from visuotactile.models import build_model
from visuotactile.models import precision as prec

CPU = torch.device("cpu")
needs_bf16 = pytest.mark.skipif(not prec.bf16_supported(CPU),
                                reason="this CPU has no AVX512-BF16/AMX")


def test_unknown_precision_is_refused_by_name():
    with pytest.raises(InputError, match="unknown precision 'fp16'; expected one of fp32, bf16"):
        prec.check_precision("fp16", CPU)


def test_bf16_without_hardware_support_is_refused(monkeypatch):
    monkeypatch.setattr(prec, "bf16_supported", lambda device: False)
    with pytest.raises(InputError, match="use --precision fp32"):
        prec.check_precision("bf16", CPU)
    assert prec.check_precision("fp32", CPU) == "fp32"


def test_fp32_is_plain_float32_with_the_default_layout():
    net = build_model("vtnet", 1, width=0.25).eval()
    x = (torch.rand(1, 1, 40, 40, 40) < 0.05).float()
    with torch.no_grad(), prec.autocast("fp32", CPU):
        out = net(x)
    assert out.dtype == torch.float32
    assert prec.memory_format("fp32", CPU) == torch.contiguous_format


@needs_bf16
def test_bf16_network_output_is_close_to_float32():
    torch.manual_seed(0)
    net = build_model("vtnet", 4, width=0.25).eval()
    x = (torch.rand(2, 4, 40, 40, 40) < 0.05).float()
    with torch.no_grad():
        ref = net(x)
        fmt = prec.memory_format("bf16", CPU)
        assert fmt == torch.channels_last_3d
        net.to(memory_format=fmt)
        with prec.autocast("bf16", CPU):
            out = net(x.contiguous(memory_format=fmt))
    # the prior map is float32, so the logits come back float32; bfloat16 keeps 8 bits of
    # mantissa, so they agree to about a hundredth of a logit, and the 0.5 decisions nearly all
    assert out.dtype == torch.float32
    assert (out - ref).abs().max() < 0.05
    assert ((out > 0) == (ref > 0)).float().mean() > 0.999


def test_module_docstring_example_runs():
    import doctest

    assert doctest.testmod(prec).failed == 0
