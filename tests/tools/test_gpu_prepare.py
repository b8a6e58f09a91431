"""tools/gpu_prepare.sh builds the data the model card of `cnn` says it was trained on."""
import re
import shlex
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "tools" / "gpu_prepare.sh"
CARD = ROOT / "src" / "visuotactile" / "models" / "weights" / "cnn.md"


def _out(words):
    return words[words.index("--out") + 1]


def _without_workers(words):
    if "--workers" not in words:
        return words
    i = words.index("--workers")
    return words[:i] + words[i + 2:]


def _card_commands():
    line = next(l for l in CARD.read_text().splitlines() if l.startswith("- data:"))
    text = line.split("built by:", 1)[1]
    commands = [c.strip() for c in text.split(";")]
    first = shlex.split(commands[0])
    sensing = [w for flag in ("--touch-model", "--noise", "--distance", "--moves",
                              "--contact-error")
               for w in (flag, first[first.index(flag) + 1])]
    out = {}
    for c in commands:
        words = shlex.split(c.replace("(same sensing flags)", " ".join(sensing)))
        out[_out(words)] = words
    return out


def _script_commands():
    text = SCRIPT.read_text().replace("\\\n", " ")
    sensing = re.search(r"^sensing=\((.*)\)$", text, re.M).group(1)
    text = text.replace('"${sensing[@]}"', sensing)
    out = {}
    for line in text.splitlines():
        if '"${VT[@]}" dataset build' in line or '"${VT[@]}" dataset merge' in line:
            words = shlex.split(line.split('"${VT[@]}"', 1)[1].replace('"$SHARED"', "../shared/ycb"))
            words = ["visuotactile"] + words
            out[_out(words)] = words
    return out


def test_the_script_builds_what_the_model_card_says():
    card, script = _card_commands(), _script_commands()
    assert sorted(card) == sorted(script) == ["data/ft.h5", "data/proc_solid_ft.h5",
                                              "data/ycb_ft.h5"]
    for out, words in card.items():
        # the worker count is the machine's; every other word decides the views
        assert _without_workers(script[out]) == _without_workers(words), out


def test_the_script_parses():
    assert subprocess.run(["bash", "-n", str(SCRIPT)]).returncode == 0
