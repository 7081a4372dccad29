"""The documentation against the code: the generated parameter table, the paper file's
comments, and every relative link."""
import re
from pathlib import Path

from angle_coverage_ros.core.parameters import MissionParameters, load_parameters
from angle_coverage_ros.core.parameters import SPECS as MISSION_SPECS
from angle_coverage_ros.ros.settings import ROS_SPECS
from angle_coverage_ros.parameter_table import render_table, table_in, yaml_comments
from support import REPO

PAPER = REPO / "config" / "paper.yaml"
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
TABLE_DOC = REPO / "docs" / "running.md"

STOPWORDS = {"the", "of", "a", "an", "and", "or", "in", "on", "to", "for", "is", "be", "by",
             "as", "at", "from", "with", "this", "that", "its", "every", "each", "it", "than"}


def words(text: str) -> set[str]:
    """Content words of a text: tokens such as z_c or all_within_radius, and their parts."""
    out = set()
    for token in re.findall(r"[a-z][a-z0-9]*(?:_[a-z0-9]+)*", text.lower()):
        out |= {token, *token.split("_")}
    return {w for w in out if len(w) >= 2 and w not in STOPWORDS}

SPECS = MISSION_SPECS + ROS_SPECS   # every key of a parameter file


def test_parameter_table_is_the_generated_one():
    doc = table_in(TABLE_DOC.read_text())
    assert doc == render_table(), ("docs/running.md's parameter table differs from the "
                                   "specification: run python -m angle_coverage_ros."
                                   "parameter_table --update docs/running.md")


def test_table_has_every_key_once():
    table = render_table()
    for s in SPECS:
        assert table.count(f"| `{s.key}` |") == 1, s.key


def test_paper_file_holds_every_key_with_a_comment():
    comments = yaml_comments(PAPER)
    assert set(comments) == {s.key for s in SPECS}
    for s in SPECS:
        assert comments[s.key], f"{s.key} has no comment in config/paper.yaml"


def test_paper_file_comments_speak_of_their_keys():
    """Each comment shares a content word with its key's description or name: a robust check
    that it is about this key (it catches a missing or misplaced comment, not a reworded one)."""
    comments = yaml_comments(PAPER)
    wrong = [(s.key, comments.get(s.key), s.description) for s in SPECS
             if not words(comments.get(s.key, "")) & (words(s.description)
                                                      | words(s.key.rsplit(".", 1)[1]))]
    assert not wrong, wrong


def test_paper_file_values_are_the_defaults():
    """MissionParameters() is the paper's case, as config/paper.yaml states it."""
    assert load_parameters(PAPER) == MissionParameters()


LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def relative_links(text: str) -> list[str]:
    text = re.sub(r"```.*?```", "", text, flags=re.S)   # code blocks hold no links
    return [t for t in LINK.findall(text) if not re.match(r"[a-z][a-z0-9+.-]*:|#", t)]


def anchors(doc: Path) -> set[str]:
    """The anchors GitHub gives a markdown file's headings."""
    text = re.sub(r"```.*?```", "", doc.read_text(), flags=re.S)
    out = set()
    for heading in re.findall(r"^#{1,6}\s+(.*?)\s*$", text, flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-")
        out.add(slug)
    return out


def test_relative_links_point_to_existing_files():
    assert (REPO / "README.md").is_file() and len(DOCS) > 1
    missing = [(str(doc.relative_to(REPO)), t) for doc in DOCS
               for t in relative_links(doc.read_text())
               if not (doc.parent / t.split("#", 1)[0]).exists()]
    assert not missing, missing


def test_links_into_markdown_name_existing_headings():
    wrong = []
    for doc in DOCS:
        for t in relative_links(doc.read_text()):
            path, _, anchor = t.partition("#")
            target = doc.parent / path
            if anchor and target.suffix == ".md" and target.is_file() \
                    and anchor not in anchors(target):
                wrong.append((str(doc.relative_to(REPO)), t))
    assert not wrong, wrong


def test_the_readme_starts_a_user_quickly_and_its_colcon_route_installs_every_dependency():
    """A five-minute page: at most 10 kB, the quick start among its first 20 lines; the pip
    line of the colcon route names every package setup.py requires (ROS 2 brings numpy,
    colcon setuptools)."""
    text = (REPO / "README.md").read_text()
    assert len(text.encode()) <= 10_000
    assert "## Quick start" in text.splitlines()[:20]
    setup = (REPO / "setup.py").read_text()
    required = re.search(r"install_requires=\[(.*?)\]", setup, flags=re.S).group(1)
    names = {re.match(r"[A-Za-z0-9_\-]+", r).group(0)
             for r in re.findall(r'"([^"]+)"', required)} - {"setuptools", "numpy"}
    pip = re.search(r"^pip install (.*?)# for the Python", text, flags=re.S | re.M).group(1)
    listed = {re.match(r"[A-Za-z0-9_\-]+", w.strip('"')).group(0)
              for w in pip.replace("\\", " ").split()}
    assert names <= listed, names - listed
