"""Finding ROS packages without ROS: ``$(find PKG)`` in xacro and ``package://PKG/...`` meshes.

A published hand description is a ROS package (a folder holding ``package.xml``); its xacro
files name each other with ``$(find PKG)`` and its meshes with ``package://PKG/...``. ROS
resolves both with ``rospack`` or ``ament_index_python``; handpinch looks the package up
itself, in this order (the first folder that has it wins):

1. each folder given as ``package_dirs`` (``--package-dir``): the folder itself, its children
   and a few levels further down (``MAX_DEPTH``), skipping hidden folders and folders marked
   ``COLCON_IGNORE`` / ``CATKIN_IGNORE`` / ``AMENT_IGNORE``, never descending into a package,
   and visiting at most ``MAX_ENTRIES`` directory entries so a huge folder cannot stall it;
2. the package holding the model file (its folder or one above that holds a package.xml);
3. ``ROS_PACKAGE_PATH`` (``os.pathsep``-separated folders, searched like 1);
4. ``AMENT_PREFIX_PATH``: ``PREFIX/share/PKG`` for each prefix.

A package is a folder whose ``package.xml`` has ``<name>PKG</name>``, or, failing that, a
folder named PKG (the layout Pinocchio's ``package_dirs`` expect; above the model file only
a folder holding a package.xml counts). A package that is found
becomes an allowed folder: includes and meshes may be read from it, and from nothing outside
the model folder and the given folders.
"""

from __future__ import annotations

import contextlib
import io
import os
import threading
from collections import deque
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ModelError
from .xmlsafe import parse_xml_text

__all__ = ["MAX_DEPTH", "MAX_ENTRIES", "PackageIndex", "find_package", "package_candidates",
           "xacro_hooks"]

#: Levels below a package folder that are searched (the folder itself is level 0).
MAX_DEPTH = 4
#: Directory entries one search root may list before its search stops.
MAX_ENTRIES = 20_000
_IGNORE_MARKERS = frozenset({"COLCON_IGNORE", "CATKIN_IGNORE", "AMENT_IGNORE"})
_MAX_MANIFEST = 2**20
_MAX_XACRO = 64 * 2**20
_SHOWN = 5  # folders listed in a "not found" message before "and N more"
# xacro keeps its state in module globals, so one expansion runs at a time.
_XACRO_LOCK = threading.RLock()


def _manifest_name(path: Path) -> str:
    """The ``<name>`` of a package.xml, or "" when it cannot be read safely."""
    try:
        if path.stat().st_size > _MAX_MANIFEST:
            return ""
        root = parse_xml_text(path.read_bytes(), str(path))
    except (OSError, ModelError):
        return ""
    return (root.findtext("name") or "").strip() if root.tag == "package" else ""


@dataclass
class _Scan:
    """Packages under one search root: by package.xml name and by folder name."""

    by_manifest: dict[str, Path] = field(default_factory=dict)
    by_folder: dict[str, Path] = field(default_factory=dict)
    truncated: bool = False
    missing: bool = False


def _scan(root: Path, max_depth: int, max_entries: int) -> _Scan:
    """Breadth-first walk of ``root`` down to ``max_depth``, listing at most ``max_entries``."""
    scan, seen, listed = _Scan(), set(), 0
    if not root.is_dir():
        scan.missing = True
        return scan
    queue = deque([(root, 0)])
    while queue:
        folder, depth = queue.popleft()
        real = os.path.realpath(folder)
        if real in seen:  # a symlink loop or two links to one folder
            continue
        seen.add(real)
        entries = []
        try:
            with os.scandir(folder) as listing:
                for entry in listing:
                    listed += 1
                    if listed > max_entries:
                        scan.truncated = True
                        return scan
                    entries.append(entry)
        except OSError:
            continue  # unreadable folders are skipped, as rospack does
        names = {e.name for e in entries}
        if names & _IGNORE_MARKERS:
            continue
        # Installed trees do not always agree with package.xml (example-robot-data's share
        # folder holds "example_robot_descriptions"), so the folder name is a fallback.
        scan.by_folder.setdefault(folder.name, folder)
        if "package.xml" in names:
            name = _manifest_name(folder / "package.xml")
            if name:
                scan.by_manifest.setdefault(name, folder)
            continue  # packages do not nest
        if depth < max_depth:
            for entry in sorted(entries, key=lambda e: e.name):
                if not entry.name.startswith(".") and _is_dir(entry):
                    queue.append((Path(entry.path), depth + 1))
    return scan


def _is_dir(entry: os.DirEntry) -> bool:
    try:
        return entry.is_dir()
    except OSError:
        return False


def _split(value: str | None) -> list[str]:
    return [p for p in (value or "").split(os.pathsep) if p]


class PackageIndex:
    """Where ROS packages are, for one model: searched lazily, each root at most once.

    Parameters
    ----------
    package_dirs : folders the user named (``--package-dir``), searched first.
    model : the model file; the package holding it is searched next.
    env : environment to read ``ROS_PACKAGE_PATH`` and ``AMENT_PREFIX_PATH`` from (default
        ``os.environ`` at construction).
    max_depth, max_entries : bounds of the search below each folder.
    """

    def __init__(
        self,
        package_dirs: Sequence[str | os.PathLike] = (),
        *,
        model: str | os.PathLike | None = None,
        env: Mapping[str, str] | None = None,
        max_depth: int = MAX_DEPTH,
        max_entries: int = MAX_ENTRIES,
    ):
        env = os.environ if env is None else env
        self.package_dirs = tuple(Path(d) for d in package_dirs)
        self.model_folder = Path(model).parent if model is not None else None
        self.ros_package_path = tuple(Path(p) for p in _split(env.get("ROS_PACKAGE_PATH")))
        self.ament_prefixes = tuple(Path(p) for p in _split(env.get("AMENT_PREFIX_PATH")))
        self.max_depth, self.max_entries = max_depth, max_entries
        self.found: dict[str, Path] = {}
        self._scans: dict[Path, _Scan] = {}

    def _scanned(self, root: Path) -> _Scan:
        if root not in self._scans:
            self._scans[root] = _scan(root, self.max_depth, self.max_entries)
        return self._scans[root]

    def _enclosing(self, name: str) -> Path | None:
        """The model's own package: its folder or one above, holding a package.xml, that is
        package ``name`` (by the manifest's name or the folder's).

        Only a folder with a package.xml counts here, so a model cannot reach an arbitrary
        folder above it (``/home``) by naming it.
        """
        if self.model_folder is None:
            return None
        folder = Path(os.path.abspath(self.model_folder))
        for candidate in [folder, *folder.parents][: self.max_depth + 1]:
            manifest = candidate / "package.xml"
            if manifest.is_file() and name in (candidate.name, _manifest_name(manifest)):
                return candidate
        return None

    def lookup(self, name: str) -> Path | None:
        """The folder (absolute) of package ``name``, or None when no searched folder has it."""
        if name in self.found:
            return self.found[name]
        hit = None
        if name and "/" not in name and name not in (".", ".."):
            hit = self._search(name)
        if hit is not None:  # absolute, as ROS gives it: xacro joins relative paths to the file's
            hit = self.found[name] = Path(os.path.abspath(hit))
        return hit

    def _walked(self, roots: tuple[Path, ...], name: str) -> Path | None:
        for root in roots:
            scan = self._scanned(root)
            hit = scan.by_manifest.get(name) or scan.by_folder.get(name)
            if hit is not None:
                return hit
        return None

    def _search(self, name: str) -> Path | None:
        hit = self._walked(self.package_dirs, name) or self._enclosing(name)
        hit = hit or self._walked(self.ros_package_path, name)
        if hit is not None:
            return hit
        for prefix in self.ament_prefixes:
            if (prefix / "share" / name).is_dir():
                return prefix / "share" / name
        return None

    def find(self, name: str, where: str | os.PathLike | None = None) -> Path:
        """The folder of package ``name``.

        Raises
        ------
        ModelError
            No searched folder has it; the one-line message names the package and the folders
            searched. ``where`` is the file that asked for it.
        """
        hit = self.lookup(name)
        if hit is None:
            raise ModelError(where, f"package '{name}' not found; searched: {self.searched()}")
        return hit

    def searched(self) -> str:
        """The searched folders, shortened to a few, for a one-line message."""
        labels = [self._label(root, "") for root in self.package_dirs]
        if self.model_folder is not None:
            labels.append(f"{self.model_folder} and above")
        labels += [self._label(root, "ROS_PACKAGE_PATH ") for root in self.ros_package_path]
        labels += [f"AMENT_PREFIX_PATH {p / 'share'}" for p in self.ament_prefixes]
        if not labels:
            return "nothing (pass --package-dir with the folder that holds it)"
        more = len(labels) - _SHOWN
        shown = ", ".join(labels[:_SHOWN])
        return f"{shown} and {more} more" if more > 0 else shown

    def _label(self, root: Path, prefix: str) -> str:
        scan = self._scans.get(root)
        note = ""
        if scan is not None and scan.missing:
            note = " (no such folder)"
        elif scan is not None and scan.truncated:
            note = f" (stopped after {self.max_entries} entries)"
        return f"{prefix}{root}{note}"

    def allowed(self) -> tuple[Path, ...]:
        """Folders files may be read from: the given folders and every package found."""
        return tuple(Path(os.path.realpath(p)) for p in (*self.package_dirs, *self.found.values()))


def find_package(
    name: str,
    package_dirs: Sequence[str | os.PathLike] = (),
    *,
    model: str | os.PathLike | None = None,
    where: str | os.PathLike | None = None,
) -> Path:
    """The folder of ROS package ``name`` (see the module docstring for the search order).

    Raises
    ------
    ModelError
        The package is not found; the message names it and the folders searched.
    """
    return PackageIndex(package_dirs, model=model).find(name, where)


def _inside(path: str | os.PathLike, allowed: Sequence[Path]) -> bool:
    real = Path(os.path.realpath(path))
    return any(real == a or a in real.parents for a in allowed)


def package_candidates(mf, filename: str) -> tuple[list[Path], tuple[Path, ...]]:
    """Files a ``package://PKG/rest`` mesh may be, and the folders it may be read from.

    The package found by the model's index comes first; then ``DIR/PKG/rest`` for each given
    folder and the model folder (``rest`` with and without the package name), for models that
    ship meshes beside the file.
    """
    index = mf.packages or PackageIndex(mf.package_dirs, model=mf.path)
    rest = filename[len("package://") :]
    name, _, inner = rest.partition("/")
    folder = index.lookup(name)
    candidates = [*(d / rest for d in mf.package_dirs), mf.folder / rest, mf.folder / inner]
    allowed = (mf.folder, *mf.package_dirs)
    if folder is not None:
        candidates.insert(0, folder / inner)
        allowed = (*allowed, Path(os.path.realpath(folder)))
    return candidates, allowed


class _XacroGuard:
    """The resolver and file checks xacro runs with; keeps the first error it raised."""

    def __init__(self, index: PackageIndex, base: Path, where: Path):
        self.index, self.base, self.where = index, Path(os.path.realpath(base)), where
        self.error: ModelError | None = None

    def _fail(self, err: ModelError) -> ModelError:
        self.error = self.error or err
        return err

    def _current(self) -> str:
        import xacro

        stack = [f for f in (xacro.filestack or []) if f]
        return stack[-1] if stack else str(self.where)

    def find(self, name: str) -> str:
        try:
            return str(self.index.find(name, self._current()))
        except ModelError as err:
            raise self._fail(err) from None

    def check(self, filename: str, what: str) -> None:
        allowed = (self.base, *self.index.allowed())
        if not _inside(filename, allowed):
            raise self._fail(ModelError(self._current(), f"{what} '{filename}' is outside the model folder "
                                        f"{self.base} and the package folders; refused "
                                        "(pass --package-dir to allow another folder)"))

    def wrap_abs(self, original):
        def abs_filename_spec(spec):
            result = original(spec)
            self.check(result, "file")
            return result

        return abs_filename_spec

    def wrap_parse(self, original):
        def parse(inp, filename=None):
            if inp is not None or not filename:
                return original(inp, filename)
            import xacro

            full = os.path.join(xacro.root_dir, filename)
            self.check(full, "include")
            if not os.path.isfile(full):
                return original(inp, filename)  # xacro's own error (and its optional="true")
            if os.path.getsize(full) > _MAX_XACRO:
                raise self._fail(ModelError(full, "larger than 64 MB; refused"))
            with open(full, "rb") as f:
                data = f.read()
            try:  # the same checks as any model file: no DTD or entities, well-formed
                parse_xml_text(data, full)
            except ModelError as err:
                raise self._fail(err) from None
            return original(io.BytesIO(data), filename)

        return parse


@contextlib.contextmanager
def xacro_hooks(index: PackageIndex, base: Path, where: Path) -> Iterator[_XacroGuard]:
    """Run xacro with ``$(find)`` answered by ``index`` and files kept inside allowed folders.

    The ``xacro`` package resolves ``$(find PKG)`` through ``ament_index_python`` and opens
    included files anywhere; inside this block its module-level resolver and file functions
    are replaced, and restored on exit. xacro keeps its state in module globals, so the block
    holds a lock: expansions from several threads run one after another.
    """
    import xacro
    from xacro import substitution_args as sa

    guard = _XacroGuard(index, base, where)
    with _XACRO_LOCK:
        saved = sa._eval_find, xacro.abs_filename_spec, xacro.parse
        sa._eval_find = guard.find  # what ``$(find PKG)`` calls, looked up at each call
        xacro.abs_filename_spec = guard.wrap_abs(saved[1])  # includes and load_yaml
        xacro.parse = guard.wrap_parse(saved[2])  # every xacro file read
        try:
            yield guard
        finally:
            sa._eval_find, xacro.abs_filename_spec, xacro.parse = saved
