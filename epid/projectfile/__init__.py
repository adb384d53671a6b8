"""The project file on disk: which file (:mod:`.lookup`), reading it (:mod:`.read`), its
text (:mod:`.write`, tomlkit) and the locked, atomic save (:mod:`.save`).

The model it holds (sections, keys, units, ranges, checks) is :mod:`epid.params`; this
package is the only one that touches the file.
"""

from epid.projectfile.lookup import CEILING_ENV, ENV, ProjectChoice, find_project, open_project
from epid.projectfile.read import (
    DEFAULT_PROJECT,
    decode_project,
    load_project,
    parse_project,
    project_from_dict,
    read_project_bytes,
    read_project_text,
)
from epid.projectfile.save import (
    LOCK_TIMEOUT,
    check_backup,
    check_save_target,
    save_project,
    write_atomic,
    write_project_text,
)
from epid.projectfile.write import dumps_project, key_comment, new_project_text

__all__ = [
    "CEILING_ENV", "DEFAULT_PROJECT", "ENV", "LOCK_TIMEOUT", "ProjectChoice", "check_backup",
    "check_save_target", "decode_project", "dumps_project", "find_project", "key_comment",
    "load_project", "new_project_text", "open_project", "parse_project", "project_from_dict",
    "read_project_bytes", "read_project_text", "save_project", "write_atomic",
    "write_project_text",
]  # fmt: skip
