"""PointStore: teach/rename/delete/get/list, validation, schema versions, and the file under
concurrent processes and a process killed in the middle of a write."""
import multiprocessing
import os
import signal
import sqlite3
import threading
import time

import pytest

from modbot_program import Point, PointError, PointStore, Pose, ProgramError
from modbot_program.points import APPLICATION_ID, SCHEMA_VERSION
from store_tools import damage, damaged_store

J = ["joint1", "joint2", "joint3"]
FORK = multiprocessing.get_context("fork")


@pytest.fixture
def db(tmp_path):
    return str(tmp_path / "points.db")


@pytest.fixture
def store(db):
    with PointStore(db) as s:
        yield s


# --- the API ----------------------------------------------------------------------------------
def test_teach_get_list(store):
    pose = Pose("tcp", (0.3, -0.1, 0.25), (0.0, 0.0, 0.0, 1.0))
    p = store.teach("Pick", J, [0.1, -0.2, 1e-17], pose)
    assert isinstance(p, Point)
    assert (p.name, p.joint_names, p.positions, p.pose) == ("Pick", tuple(J), (0.1, -0.2, 1e-17), pose)
    assert store.get("Pick") == p
    assert p.joints() == {"joint1": 0.1, "joint2": -0.2, "joint3": 1e-17}
    store.teach("Home", J, [0, 0, 0])
    assert store.get("Home").pose is None
    assert [q.name for q in store.list()] == ["Home", "Pick"]
    assert len(store) == 2 and "pick" in store and "Place" not in store


def test_values_survive_reopening_bit_for_bit(db):
    values = [0.1 + 0.2, -3.141592653589793, 2.0 ** -40]
    with PointStore(db) as s:
        s.teach("P1", J, values, Pose("tool0", (1 / 3, 2 / 3, 0.1), (0.0, 0.0, 0.7071067811865476, 0.7071067811865476)))
    with PointStore(db) as s:
        p = s.get("P1")
    assert list(p.positions) == values
    assert p.pose.position == (1 / 3, 2 / 3, 0.1)


def test_teach_again_replaces_values_and_keeps_the_creation_time(store):
    first = store.teach("P1", J, [0, 0, 0])
    time.sleep(0.01)
    second = store.teach("p1", J, [1, 2, 3])                  # any case names the same point
    assert second.name == "P1"                                 # the spelling it was taught with
    assert second.positions == (1.0, 2.0, 3.0)
    assert second.created == first.created and second.updated > first.updated
    assert len(store) == 1


def test_names_are_case_insensitive(store):
    store.teach("Home", J, [0, 0, 0])
    assert store.get("HOME").name == "Home"
    assert store.find("hOmE").name == "Home"


def test_rename(store):
    store.teach("P1", J, [0, 0, 0])
    store.teach("P2", J, [1, 1, 1])
    before = store.get("P1")
    time.sleep(0.01)
    renamed = store.rename("P1", "Approach")
    assert renamed.positions == before.positions and renamed.created == before.created
    assert renamed.updated > before.updated
    assert [p.name for p in store.list()] == ["Approach", "P2"]
    assert store.rename("approach", "APPROACH").name == "APPROACH"     # a change of case alone is fine
    with pytest.raises(PointError, match=r"^cannot rename 'APPROACH' to 'p2': a point 'P2' exists$"):
        store.rename("APPROACH", "p2")
    with pytest.raises(PointError, match=r"^unknown point 'P1'$"):
        store.rename("P1", "P3")
    with pytest.raises(PointError, match=r"^bad new point name '3P'"):
        store.rename("P2", "3P")
    assert [p.name for p in store.list()] == ["APPROACH", "P2"]           # nothing changed by the errors


def test_delete(store):
    store.teach("P1", J, [0, 0, 0])
    store.delete("p1")
    assert store.list() == []
    with pytest.raises(PointError, match=r"^unknown point 'P1'$"):
        store.delete("P1")
    with pytest.raises(PointError, match=r"^unknown point 'P1'$"):
        store.get("P1")
    assert store.find("P1") is None


@pytest.mark.parametrize("name, why", [
    ("", "use a letter or '_' first"), ("1abc", "use a letter or '_' first"), ("my point", "use a letter"),
    ("P-1", "use a letter"), ("Pé", "use a letter"), ("x" * 65, "at most 64 characters"),
    ("ptp", "PTP is a keyword"), ("End", "END is a keyword"), ("VEL", "VEL is a keyword"), (None, "a name is a string"),
])
def test_bad_names(store, name, why):
    with pytest.raises(PointError, match=r"^bad point name .*" + why):
        store.teach(name, J, [0, 0, 0])
    assert len(store) == 0


@pytest.mark.parametrize("joints, values, pose, message", [
    (J, [0, 0], None, "expected 3 numbers, got 2"),
    (J, [0, float("nan"), 0], None, "every value must be finite"),
    (J, [0, "a", 0], None, "expected numbers"),
    ([], [], None, "no joints"),
    (["joint1", "joint1"], [0, 0], None, "a joint is named twice"),
    ("joint1", [0], None, "joint names must be non-empty strings"),
    (J, [0, 0, 0], Pose("", (0, 0, 0)), "the link must be a non-empty string"),
    (J, [0, 0, 0], Pose("tcp", (0, 0)), "pose position: expected 3 numbers"),
    (J, [0, 0, 0], Pose("tcp", (0, 0, 0), (0, 0, 0, 2)), "expected a unit quaternion"),
])
def test_bad_values(store, joints, values, pose, message):
    with pytest.raises(PointError, match=message):
        store.teach("P1", joints, values, pose)
    assert len(store) == 0


def test_pose_forms_and_normalisation(store):
    p = store.teach("A", J, [0, 0, 0], ("tcp", (1, 2, 3), (0, 0, 0, 1.0004)))
    assert p.pose == Pose("tcp", (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0))
    q = store.teach("B", J, [0, 0, 0], {"link": "tool0", "position": [0, 0, 1]})
    assert q.pose.orientation == (0.0, 0.0, 0.0, 1.0)


def test_errors_are_the_packages_error_type(store):
    with pytest.raises(ProgramError):
        store.get("nothing")
    assert issubclass(PointError, ValueError)                  # the CLI turns it into one line, exit 2


def test_default_path_is_under_ros_home(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv("ROS_HOME", raising=False)
    with PointStore() as s:
        s.teach("P1", J, [0, 0, 0])
    assert os.path.isfile(tmp_path / ".ros" / "modbot" / "points.db")


def test_default_path_honours_ros_home(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("ROS_HOME", str(tmp_path / "elsewhere"))
    with PointStore() as s:
        s.teach("P1", J, [0, 0, 0])
    assert os.path.isfile(tmp_path / "elsewhere" / "modbot" / "points.db")
    assert not os.path.exists(tmp_path / "home" / ".ros")


def test_a_missing_file_is_an_error_when_not_creating(tmp_path):
    with pytest.raises(PointError, match="no point store at"):
        PointStore(str(tmp_path / "nope.db"), create=False)
    assert not os.path.exists(tmp_path / "nope.db")


# --- transactions -----------------------------------------------------------------------------
def test_a_transaction_is_all_or_nothing(store):
    store.teach("Keep", J, [0, 0, 0])
    with pytest.raises(RuntimeError):
        with store.transaction():
            store.teach("A", J, [1, 1, 1])
            store.rename("Keep", "Renamed")
            raise RuntimeError("boom")
    assert store.names() == ["Keep"]
    with store.transaction():
        store.teach("A", J, [1, 1, 1])
        with store.transaction():                               # nested: joins the outer one
            store.teach("B", J, [2, 2, 2])
    assert store.names() == ["A", "B", "Keep"]


def test_a_failing_call_inside_a_transaction_rolls_back_the_whole_transaction(store):
    with pytest.raises(PointError):
        with store.transaction():
            store.teach("A", J, [1, 1, 1])
            store.delete("not there")
    assert store.names() == []


def test_threads_share_one_store(store):
    def work(k):
        for i in range(50):
            store.teach(f"T{k}_{i}", J, [k, i, 0])
    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(store) == 200


# --- the file ---------------------------------------------------------------------------------
def test_wal_mode_and_schema_version(db, store):
    store.teach("P1", J, [0, 0, 0])
    conn = sqlite3.connect(db)
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 1
    assert conn.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
    conn.close()


def test_a_newer_schema_is_refused_and_left_alone(db):
    with PointStore(db) as s:
        s.teach("P1", J, [0, 0, 0])
    conn = sqlite3.connect(db)
    conn.execute("PRAGMA user_version = 7")
    conn.commit()
    conn.close()
    with pytest.raises(PointError, match=r"schema version 7, newer than this modbot's 1"):
        PointStore(db)
    conn = sqlite3.connect(db)
    assert conn.execute("PRAGMA user_version").fetchone()[0] == 7
    assert conn.execute("SELECT name FROM points").fetchall() == [("P1",)]
    conn.close()


def _sqlite_file(path, *statements, wal=False):
    conn = sqlite3.connect(path)
    if wal:
        conn.execute("PRAGMA journal_mode = WAL")
    for statement in statements:
        conn.execute(statement)
    conn.commit()
    conn.close()


REFUSED = {   # what a user might give as --points by mistake, and why it is refused
    "ordinary SQLite file": (lambda db: _sqlite_file(db, "CREATE TABLE accounts (id INTEGER)"),
                             "an SQLite file of another application"),
    "foreign points table": (lambda db: _sqlite_file(db, "CREATE TABLE points (x REAL, y REAL)",
                                                     "INSERT INTO points VALUES (1, 2)"),
                             "an SQLite file of another application"),
    "foreign WAL file": (lambda db: _sqlite_file(db, "CREATE TABLE points (x)", "PRAGMA user_version = 3", wal=True),
                         "an SQLite file of another application"),
    "text": (lambda db: open(db, "w").write("this is not a database, just text long enough for a header\n" * 20),
             "not an SQLite file"),
    "garbage": (lambda db: open(db, "wb").write(bytes(range(256)) * 40), "not an SQLite file"),
    "a newer store": (lambda db: (PointStore(db).close(), _sqlite_file(db, "PRAGMA user_version = 7")),
                      "schema version 7, newer than this modbot's 1"),
}


@pytest.mark.parametrize("kind", sorted(REFUSED))
def test_a_refused_file_is_left_byte_for_byte_unchanged(db, kind):
    make, reason = REFUSED[kind]
    make(db)
    folder = os.path.dirname(db)
    before = {name: open(os.path.join(folder, name), "rb").read() for name in os.listdir(folder)}
    for _ in range(2):                                        # and every later open says the same
        with pytest.raises(PointError, match=reason):
            PointStore(db)
    after = {name: open(os.path.join(folder, name), "rb").read() for name in os.listdir(folder)}
    assert after == before                                    # no byte changed, no -wal/-shm made


def test_every_sqlite_error_of_a_damaged_store_is_a_point_error_naming_the_file(db):
    damaged_store(db, J)
    with PointStore(db) as s:
        for call in (s.list, lambda: s.get("P1"), lambda: s.teach("P1", J, [0, 0, 0]),
                     lambda: s.delete("P2"), lambda: s.rename("P3", "Q3")):
            with pytest.raises(PointError) as e:
                call()
            assert str(e.value).startswith(f"{db}: ") and "PRAGMA integrity_check" in str(e.value), e.value
            assert "backup" in str(e.value)
    damage(db, 1)                                             # the schema itself
    with pytest.raises(PointError, match="PRAGMA integrity_check"):
        PointStore(db)


def test_an_empty_file_is_initialised(db):
    open(db, "w").close()
    with PointStore(db) as s:
        s.teach("P1", J, [0, 0, 0])
        assert s.names() == ["P1"]


# --- several processes ------------------------------------------------------------------------
def _writer(path, tag, n, start):
    start.wait()
    s = PointStore(path)
    for i in range(n):
        s.teach(f"{tag}_{i}", J, [i, 0, 0])
        with s.transaction():                                   # read-modify-write of a shared point
            c = s.find("Counter")
            s.teach("Counter", ["n"], [(c.positions[0] if c else 0) + 1])
    s.close()


def test_two_processes_write_at_once(db):
    PointStore(db).close()
    start = FORK.Event()
    procs = [FORK.Process(target=_writer, args=(db, tag, 100, start)) for tag in ("A", "B")]
    for p in procs:
        p.start()
    start.set()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0]                # no "database is locked"
    with PointStore(db) as s:
        names = s.names()
        assert len(names) == 201
        assert {f"A_{i}" for i in range(100)} | {f"B_{i}" for i in range(100)} <= set(names)
        assert s.get("Counter").positions == (200.0,)          # no lost update


def _hold_open_transaction(path, ready):
    s = PointStore(path)
    s.teach("Committed", J, [1, 2, 3])
    with s.transaction():
        s.teach("Uncommitted", J, [4, 5, 6])
        s.rename("Committed", "RenamedButNotCommitted")
        ready.set()
        time.sleep(60)                                          # killed here


def test_a_process_killed_mid_transaction_loses_nothing_committed(db):
    ready = FORK.Event()
    p = FORK.Process(target=_hold_open_transaction, args=(db, ready))
    p.start()
    assert ready.wait(20)
    os.kill(p.pid, signal.SIGKILL)
    p.join(10)
    assert p.exitcode == -signal.SIGKILL
    t0 = time.monotonic()
    with PointStore(db, timeout=30.0) as s:                     # opens cleanly: no stale lock
        assert s.names() == ["Committed"]
        assert s.get("Committed").positions == (1.0, 2.0, 3.0)
        s.teach("After", J, [0, 0, 0])                          # and takes writes at once
    assert time.monotonic() - t0 < 15.0                          # not the 30 s wait for a lock
    conn = sqlite3.connect(db)
    assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    conn.close()


def _commit_forever(path, conn):
    s = PointStore(path)
    i = 0
    while True:
        s.teach(f"K{i}", J, [i, i, i])                          # returns once committed
        conn.send(i)
        i += 1


def test_a_process_killed_while_committing_loses_nothing_it_committed(db):
    PointStore(db).close()
    parent, child = FORK.Pipe()
    p = FORK.Process(target=_commit_forever, args=(db, child))
    p.start()
    committed = []
    while len(committed) < 30:
        assert parent.poll(20)
        committed.append(parent.recv())
    os.kill(p.pid, signal.SIGKILL)                              # somewhere in a write
    p.join(10)
    while parent.poll(0):
        committed.append(parent.recv())
    with PointStore(db) as s:
        names = set(s.names())
        assert {f"K{i}" for i in committed} <= names
        for i in committed[::7]:
            assert s.get(f"K{i}").positions == (float(i),) * 3
        assert len(names) <= len(committed) + 1                 # at most the one in flight
    conn = sqlite3.connect(db)
    assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    conn.close()


def _lock_for(path, seconds, ready, release=None):
    s = PointStore(path)
    with s.transaction():
        s.teach("Locker", J, [0, 0, 0])
        ready.set()
        if release is not None:
            release.wait(seconds)
        else:
            time.sleep(seconds)


def test_a_writer_waits_for_another_process_then_writes(db):
    PointStore(db).close()
    ready, release = FORK.Event(), FORK.Event()
    p = FORK.Process(target=_lock_for, args=(db, 30.0, ready, release))
    p.start()
    try:
        assert ready.wait(20)
        with PointStore(db, timeout=30.0) as s:
            assert s.names() == []                              # readers never wait (WAL)
            writer = threading.Thread(target=s.teach, args=("Waiter", J, [0, 0, 0]))
            writer.start()
            writer.join(0.5)
            assert writer.is_alive()                            # waiting for the other process's lock
            release.set()
            writer.join(10)
            assert not writer.is_alive()
            assert s.names() == ["Locker", "Waiter"]            # both writes, in order
    finally:
        release.set()
        p.join(10)


def test_a_lock_held_too_long_is_a_clear_error(db):
    PointStore(db).close()
    ready = FORK.Event()
    p = FORK.Process(target=_lock_for, args=(db, 3.0, ready))
    p.start()
    try:
        assert ready.wait(20)
        with PointStore(db, timeout=0.2) as s:
            with pytest.raises(PointError, match=r"stayed locked for 0.2 s"):
                s.teach("Impatient", J, [0, 0, 0])
    finally:
        p.join(10)


def _use_inherited(store, conn):
    store.teach("FromChild", J, [0, 0, 0])
    conn.send(store.names())


def test_a_forked_child_gets_a_connection_of_its_own(store):
    store.teach("FromParent", J, [0, 0, 0])
    parent, child = FORK.Pipe()
    p = FORK.Process(target=_use_inherited, args=(store, child))
    p.start()
    assert parent.poll(20)
    assert parent.recv() == ["FromChild", "FromParent"]
    p.join(10)
    assert p.exitcode == 0
    assert store.names() == ["FromChild", "FromParent"]         # the parent's connection still works
