//! The `dump custom` parser: golden dumps written by the real LIGGGHTS (several frames in
//! one file from two MPI ranks, unsorted ids; one `write_dump` file), hand-written dumps
//! with other column orders, `diameter` instead of `radius`, no ω and a triclinic box,
//! and malformed dumps, each with the exact error (file, line, message). Never a panic.

use heapseg::engines::liggghts::dump::{parse_dump, read_dump, read_dumps};
use heapseg::error::Error;
use heapseg::frame::Frame;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/liggghts")
        .join(name)
}

const DT: f64 = 1e-5;

/// Compare with a golden CSV frame (or write it with HEAPSEG_BLESS=1).
fn golden(frame: &Frame, name: &str) {
    let path = data(name);
    if std::env::var_os("HEAPSEG_BLESS").is_some() {
        frame.write_csv(&path).unwrap();
        return;
    }
    let want = Frame::read_csv(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(frame, &want, "{name} differs from the parsed dump");
}

#[test]
fn real_multi_frame_dump_from_two_ranks() {
    let path = data("multi_frame_2ranks.dump");
    let frames = read_dump(&path).unwrap();
    let steps: Vec<u64> = frames.iter().map(|f| f.timestep).collect();
    assert_eq!(steps, [0, 20000, 40000, 60000]);
    assert_eq!(frames[0].atoms.len(), 0);
    assert!(frames.iter().skip(1).all(|f| f.atoms.len() == 25));
    assert_eq!(frames[3].bounds, [[0.0, 0.04], [0.0, 0.01], [0.0, 0.06]]);
    assert_eq!(frames[3].boundary, "ff ff ff");
    // ids come unsorted from the two ranks; the Frame sorts them
    let ids: Vec<u64> = frames[3].atoms.iter().map(|a| a.id).collect();
    assert!(ids.windows(2).any(|w| w[0] > w[1]), "{ids:?}");
    let f = frames[3]
        .to_frame(DT, 1, &path.display().to_string())
        .unwrap();
    assert!((f.time - 0.6).abs() < 1e-12);
    let ids: Vec<u64> = f.particles.iter().map(|p| p.id).collect();
    assert_eq!(ids, (1..=25).collect::<Vec<u64>>());
    // one value checked against the file text: atom 25's omegaz, %.17g
    let p25 = f.particles.iter().find(|p| p.id == 25).unwrap();
    assert_eq!(
        p25.omega.unwrap()[2],
        "-4.2497793473414287".parse::<f64>().unwrap()
    );
    assert_eq!(
        p25.position[0],
        "0.0083655280261534463".parse::<f64>().unwrap()
    );
    assert_eq!(p25.species, 0);
    assert_eq!(p25.radius, 0.001);
    golden(&f, "multi_frame_2ranks.last.csv");
}

#[test]
fn write_dump_file_matches_the_last_periodic_frame() {
    let single = read_dump(data("single_frame.dump")).unwrap();
    assert_eq!(single.len(), 1);
    let multi = read_dumps(&[data("multi_frame_2ranks.dump")]).unwrap();
    let a = single[0].to_frame(DT, 1, "single").unwrap();
    let b = multi[3].to_frame(DT, 1, "multi").unwrap();
    assert_eq!(a, b);
    golden(&a, "single_frame.csv");
}

const HAND: &str = "ITEM: TIMESTEP
100
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS xy xz yz ff ff ff
0 1 0
0 1 0
0 1 0
ITEM: ATOMS vz vy vx z y x diameter type id
0.3 0.2 0.1 3 2 1 0.002 2 7
-1e-3 0 0 0.5 0.5 0.5 0.004 1 3
6 5 4 0.25 0.125 0.0625 0.002 2 5
ITEM: TIMESTEP
200
ITEM: NUMBER OF ATOMS
0
ITEM: BOX BOUNDS ff ff ff
0 1
0 1
0 1
ITEM: ATOMS id type radius x y z vx vy vz
";

#[test]
fn any_column_order_diameter_no_omega_triclinic() {
    let frames = parse_dump(HAND, "hand").unwrap();
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[1].atoms.len(), 0);
    let f = frames[0].to_frame(0.5, 2, "hand").unwrap();
    assert_eq!(f.time, 50.0);
    let ids: Vec<u64> = f.particles.iter().map(|p| p.id).collect();
    assert_eq!(ids, [3, 5, 7]);
    let p7 = f.particles[2];
    assert_eq!(p7.species, 1);
    assert_eq!(p7.radius, 0.001);
    assert_eq!(p7.position, [1.0, 2.0, 3.0]);
    assert_eq!(p7.velocity, [0.1, 0.2, 0.3]);
    assert_eq!(p7.omega, None);
    assert_eq!(f.particles[0].radius, 0.002);
    assert_eq!(f.particles[0].velocity[2], -1e-3);
}

/// The parse error (line, message) of `text`.
fn parse_err(text: &str) -> (usize, String) {
    match parse_dump(text, "bad.dump") {
        Err(Error::Parse {
            file,
            line,
            message,
        }) => {
            assert_eq!(file, "bad.dump");
            (line, message)
        }
        Err(other) => panic!("expected a parse error, got {other}"),
        Ok(f) => panic!("expected a parse error, parsed {} frames", f.len()),
    }
}

const HEAD: &str = "ITEM: TIMESTEP
10
ITEM: NUMBER OF ATOMS
2
ITEM: BOX BOUNDS ff ff ff
0 1
0 1
0 1
ITEM: ATOMS id type radius x y z vx vy vz omegax omegay omegaz
";
const ROW1: &str = "1 1 0.001 0.1 0.2 0.3 0 0 0 0 0 0\n";
const ROW2: &str = "2 1 0.001 0.4 0.5 0.6 0 0 -1 0 0 0\n";

#[test]
fn the_well_formed_base_case_parses() {
    let f = parse_dump(&format!("{HEAD}{ROW1}{ROW2}"), "ok").unwrap();
    assert_eq!(f[0].atoms.len(), 2);
}

#[test]
fn truncated_atom_section() {
    let (line, msg) = parse_err(&format!("{HEAD}{ROW1}"));
    assert_eq!(line, 11);
    assert_eq!(
        msg,
        "file ends early (truncated?): NUMBER OF ATOMS = 2 but only 1 atom lines follow"
    );
}

#[test]
fn truncated_inside_a_row() {
    let (line, msg) = parse_err(&format!("{HEAD}{ROW1}2 1 0.001 0.4"));
    assert_eq!(line, 11);
    assert_eq!(
        msg,
        "expected 12 values (id type radius x y z vx vy vz omegax omegay omegaz), found 4"
    );
}

#[test]
fn truncated_header() {
    let (line, msg) = parse_err("ITEM: TIMESTEP\n10\nITEM: NUMBER OF ATOMS\n");
    assert_eq!(line, 4);
    assert_eq!(
        msg,
        "file ends early (truncated?): expected the number of atoms"
    );
    let (line, msg) = parse_err(&HEAD[..HEAD.find("0 1\n0 1").unwrap() + 4]);
    assert_eq!(line, 7);
    assert_eq!(
        msg,
        "file ends early (truncated?): expected a box bounds line"
    );
}

#[test]
fn fewer_atoms_than_announced_before_the_next_frame() {
    let (line, msg) = parse_err(&format!("{HEAD}{ROW1}{HEAD}{ROW1}{ROW2}"));
    assert_eq!(line, 11);
    assert_eq!(
        msg,
        "NUMBER OF ATOMS = 2 but only 1 atom lines before the next ITEM"
    );
}

#[test]
fn more_atoms_than_announced() {
    let (line, msg) = parse_err(&format!("{HEAD}{ROW1}{ROW2}{ROW2}"));
    assert_eq!(line, 12);
    assert_eq!(
        msg,
        "more atom lines than NUMBER OF ATOMS = 2 (or a stray line)"
    );
}

#[test]
fn bad_number() {
    let (line, msg) = parse_err(&format!(
        "{HEAD}{ROW1}2 1 0.001 0.4 0.5.1 0.6 0 0 -1 0 0 0\n"
    ));
    assert_eq!(line, 11);
    assert_eq!(msg, "column `y`: \"0.5.1\": not a number");
}

#[test]
fn nan_and_inf_are_refused() {
    let (line, msg) = parse_err(&format!(
        "{HEAD}{ROW1}2 1 0.001 0.4 0.5 0.6 0 0 nan 0 0 0\n"
    ));
    assert_eq!(line, 11);
    assert_eq!(msg, "column `vz`: nan: not finite");
    let (line, msg) = parse_err(&format!(
        "{HEAD}1 1 0.001 0.1 0.2 0.3 0 0 0 0 0 -inf\n{ROW2}"
    ));
    assert_eq!(line, 10);
    assert_eq!(msg, "column `omegaz`: -inf: not finite");
}

#[test]
fn bad_integers() {
    let (line, msg) = parse_err(&format!(
        "{HEAD}{ROW1}2.5 1 0.001 0.4 0.5 0.6 0 0 -1 0 0 0\n"
    ));
    assert_eq!(line, 11);
    assert_eq!(msg, "column `id` = \"2.5\": not a non-negative integer");
    let (line, msg) = parse_err(&HEAD.replace("\n10\n", "\nten\n"));
    assert_eq!(line, 2);
    assert_eq!(msg, "timestep \"ten\": not a non-negative integer");
    let (line, msg) = parse_err(&HEAD.replace("ATOMS\n2\n", "ATOMS\n-2\n"));
    assert_eq!(line, 4);
    assert_eq!(msg, "number of atoms \"-2\": not a non-negative integer");
}

#[test]
fn missing_and_duplicate_columns() {
    let (line, msg) = parse_err(&format!(
        "{}1 1 0.001 0.1 0.2 0.3 0 0\n",
        HEAD.replace(" vz omegax omegay omegaz", "")
            .replace(" vy", " vz")
    ));
    assert_eq!(line, 9);
    assert_eq!(
        msg,
        "ATOMS header has no column `vy` (columns: id type radius x y z vx vz); heapseg needs id, type, radius, x, y, z, vx, vy, vz"
    );
    let (line, msg) = parse_err(&HEAD.replace(" omegax omegay", " omegax omegax"));
    assert_eq!(line, 9);
    assert_eq!(msg, "ATOMS header names column `omegax` twice");
    let (line, msg) = parse_err(&HEAD.replace(" omegax omegay omegaz", " omegax"));
    assert_eq!(line, 9);
    assert_eq!(
        msg,
        "ATOMS header has some but not all of omegax, omegay, omegaz"
    );
}

#[test]
fn duplicate_id_and_bad_radius() {
    let (line, msg) = parse_err(&format!("{HEAD}{ROW1}{ROW1}"));
    assert_eq!(line, 11);
    assert_eq!(msg, "atom id 1 appears twice in this frame");
    let (line, msg) = parse_err(&format!("{HEAD}{ROW1}2 1 0 0.4 0.5 0.6 0 0 -1 0 0 0\n"));
    assert_eq!(line, 11);
    assert_eq!(msg, "atom 2: radius 0 must be positive");
}

#[test]
fn wrong_item_and_bounds() {
    let (line, msg) = parse_err("ITEM: TIMESTEPS\n10\n");
    assert_eq!(line, 1);
    assert_eq!(msg, "expected `ITEM: TIMESTEP`, found \"ITEM: TIMESTEPS\"");
    let (line, msg) = parse_err(&HEAD.replacen("0 1\n", "0 1 2\n", 1));
    assert_eq!(line, 6);
    assert_eq!(
        msg,
        "box bounds line for axis x: expected 2 numbers, found 3"
    );
    let (line, msg) = parse_err(&HEAD.replacen("0 1\n", "0 x\n", 1));
    assert_eq!(line, 6);
    assert_eq!(msg, "box bounds: \"x\": not a number");
}

#[test]
fn empty_file() {
    let (line, msg) = parse_err("");
    assert_eq!(line, 1);
    assert_eq!(msg, "no snapshot found (empty file?)");
    let (_, msg) = parse_err("\n\n");
    assert_eq!(msg, "no snapshot found (empty file?)");
}

#[test]
fn wall_type_in_a_frame_is_an_error() {
    let frames = parse_dump(
        &format!("{HEAD}{ROW1}{}", ROW2.replacen(" 1 ", " 3 ", 1)),
        "w.dump",
    )
    .unwrap();
    match frames[0].to_frame(DT, 1, "w.dump") {
        Err(Error::Parse { line, message, .. }) => {
            assert_eq!(line, 1);
            assert_eq!(
                message,
                "atom 2 has type 3: the scene has 1 species (types 1–1)"
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn garbage_never_panics() {
    // every prefix of a valid dump, and a few mangled lines, give Ok or a Parse error
    let text = format!("{HEAD}{ROW1}{ROW2}{HEAD}{ROW1}{ROW2}");
    for cut in 0..text.len() {
        if !text.is_char_boundary(cut) {
            continue;
        }
        match parse_dump(&text[..cut], "cut") {
            Ok(_) | Err(Error::Parse { .. }) => {}
            Err(e) => panic!("unexpected error kind: {e}"),
        }
    }
    for junk in [
        "ITEM: ATOMS",
        "ITEM:",
        "\u{feff}ITEM: TIMESTEP\n1",
        "1 2 3\n",
    ] {
        assert!(parse_dump(junk, "junk").is_err());
    }
}
