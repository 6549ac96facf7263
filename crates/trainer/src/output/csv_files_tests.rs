use super::*;

fn header(h: &str) -> Vec<String> {
    h.split(',').map(String::from).collect()
}

#[test]
fn csv_prefix_must_be_header_and_whole_increasing_rows() {
    let h = header("epoch,a,b");
    let check = |text: &str, below: usize, want: bool| {
        assert_eq!(
            valid_csv_prefix(text.as_bytes(), &h, below),
            want,
            "{text:?}"
        );
    };
    check("epoch,a,b\n", 0, true);
    check("epoch,a,b\n0,1,2\n1,1,2\n", 2, true);
    check("epoch,a,b\n0,1,2\n1,1,2\n", 1, false); // epoch 1 not below 1
    check("epoch,a,b\n0,1,2\n1,1", 5, false); // torn line
    check("epoch,a,b\n0,1,2\n1,1,2", 5, false); // torn line, all fields there
    check("epoch,a,b\n0,1,2\n1,1\n", 5, false); // short row
    check("epoch,a,b\n1,1,2\n1,1,2\n", 5, false); // not increasing
    check("epoch,a\n0,1\n", 5, false); // other header
    check("epoch,a,b\nx,1,2\n", 5, false); // no epoch
    check("epoch,a,b", 5, false); // torn header
}

/// A log file in a temporary run folder.
fn log(text: &str) -> (tempfile::TempDir, RunDir, PathBuf) {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = RunDir::new(tmp.path());
    let p = tmp.path().join("m.csv");
    fs::write(&p, text).expect("w");
    (tmp, dir, p)
}

#[test]
fn resume_cuts_a_log_back_to_the_recorded_row_boundary() {
    let h = header("epoch,a,b");
    let good = "epoch,a,b\n0,1,2\n1,3,4\n";
    // rows a later process appended, then a torn one
    let (_t, dir, p) = log(&format!("{good}2,9,9\n3,7,"));
    let mut f = dir
        .open_csv(&p, &h, Some((good.len() as u64, 2)))
        .expect("open");
    assert_eq!(fs::read_to_string(&p).expect("r"), good);
    f.row(&["2".into(), "5".into(), "6".into()]).expect("row");
    let len = f.sync().expect("sync");
    assert_eq!(len, fs::metadata(&p).expect("m").len());
    assert_eq!(fs::read_to_string(&p).expect("r"), format!("{good}2,5,6\n"));
    // a fresh run writes the header only
    dir.open_csv(&p, &h, None).expect("open");
    assert_eq!(fs::read_to_string(&p).expect("r"), "epoch,a,b\n");
}

#[test]
fn a_log_that_lost_rows_its_checkpoint_counted_is_an_error_naming_the_epochs() {
    let h = header("epoch,a");
    let whole = "epoch,a\n0,1\n1,1\n2,1\n3,1\n";
    // the last 3 bytes cut: epoch 3's row torn; the checkpoint after epoch 4 counted it
    let (_t, dir, p) = log(&whole[..whole.len() - 3]);
    match dir.open_csv(&p, &h, Some((whole.len() as u64, 4))) {
        Err(TrainError::Csv(CsvError::Short {
            missing,
            found,
            recorded,
            epoch: 4,
            ..
        })) => {
            assert_eq!(missing, "3–3");
            assert_eq!(
                (found, recorded),
                (whole.len() as u64 - 3, whole.len() as u64)
            );
        }
        other => panic!("expected CsvError::Short, got {other:?}"),
    }
    assert_eq!(
        fs::read(&p).expect("r"),
        &whole.as_bytes()[..whole.len() - 3],
        "nothing is cut"
    );
    // the recorded length is there but is not a row boundary (rewritten rows)
    let (_t, dir, p) = log("epoch,a\n0,1\n1,22\n2,1\n");
    let e = dir
        .open_csv(&p, &h, Some(("epoch,a\n0,1\n1,1\n".len() as u64, 2)))
        .expect_err("not a boundary");
    assert!(
        matches!(
            &e,
            TrainError::Csv(CsvError::NotAsRecorded { epoch: 2, .. })
        ),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(msg.contains("m.csv") && msg.contains("epoch 2"), "{msg}");
}

#[test]
fn rows_are_written_as_before_the_csv_crate() {
    let (_t, dir, p) = log("");
    let columns: Arc<[String]> = ["a", "b", "c", "d", "e"].map(String::from).into();
    let mut f = dir.open_csv(&p, &csv_header(&columns), None).expect("open");
    let row = Row {
        epoch: 7,
        columns: columns.clone(),
        values: vec![Some(0.1), Some(f64::NAN), None, Some(1e-7), Some(-2.5e20)],
    };
    f.row(&row.fields()).expect("row");
    f.sync().expect("sync");
    // the fields joined by commas, as the hand-written writer did: Display of each float
    let expected = format!(
        "epoch,a,b,c,d,e\n7,{},{},,{},{}\n",
        0.1,
        f64::NAN,
        1e-7,
        -2.5e20
    );
    assert_eq!(fs::read_to_string(&p).expect("r"), expected);
    assert_eq!(
        expected.lines().nth(1),
        Some("7,0.1,NaN,,0.0000001,-250000000000000000000")
    );
    let back = read_rows(&p).expect("read");
    assert_eq!(back.len(), 1);
    assert_eq!(
        (back[0].epoch, back[0].get("a"), back[0].get("c")),
        (7, Some(0.1), None)
    );
    assert!(back[0].get("b").is_some_and(f64::is_nan));
}

#[test]
fn a_parse_error_names_the_file_and_line_and_is_not_an_io_error() {
    let check = |text: &str, line: u64| {
        let (_t, _dir, p) = log(text);
        match read_rows(&p) {
            Err(TrainError::Csv(CsvError::Parse { line: l, path, .. })) => {
                assert_eq!((l, path), (line, p.clone()), "{text:?}");
            }
            other => panic!("{text:?}: expected a parse error, got {other:?}"),
        }
    };
    check("epoch,a\n0,1\n1,x\n", 3);
    check("epoch,a\n0,1\n1,2,3\n", 3);
    check("epoch,a\n0,1\nz,2\n", 3);
    check("step,a\n0,1\n", 1);
    let tmp = tempfile::tempdir().expect("tmp");
    assert!(matches!(
        read_rows(&tmp.path().join("none.csv")),
        Err(TrainError::Io { .. })
    ));
}

#[test]
fn deployed_files_round_trip_and_quote_what_needs_it() {
    let tmp = tempfile::tempdir().expect("tmp");
    let columns: Arc<[String]> = ["support_rate"].map(String::from).into();
    let row = |v: f64| Row {
        epoch: 9,
        columns: columns.clone(),
        values: vec![Some(v)],
    };
    let d = Deployed {
        label: "noise".into(),
        key: "policy.quantum.noise.depolarizing".into(),
        rows: vec![("0.01".into(), row(0.5)), ("[1, 2]".into(), row(0.25))],
    };
    write_deployed(tmp.path(), &d).expect("write");
    let text = fs::read_to_string(tmp.path().join("deployed-noise.csv")).expect("r");
    assert_eq!(
        text,
        "policy.quantum.noise.depolarizing,epoch,support_rate\n0.01,9,0.5\n\"[1, 2]\",9,0.25\n"
    );
    assert_eq!(read_deployed(tmp.path()).expect("read"), vec![d]);
}

#[test]
fn timing_totals_read_by_column_name() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = RunDir::new(tmp.path());
    // epoch 0: 2 s, 1 of them evaluating, 10 steps/s of training → 10 steps
    fs::write(
        dir.timing_path(),
        "epoch,wall_s,steps_per_s,eval_s\n0,2,10,1\n1,3,4,0\n",
    )
    .expect("w");
    assert_eq!(
        read_timing_totals(tmp.path()).expect("t"),
        (5.0, 4.0, 10.0 + 12.0)
    );
    fs::write(
        dir.timing_path(),
        "epoch,wall_s,steps_per_s,eval_s\n0,2,x,1\n",
    )
    .expect("w");
    assert!(matches!(
        read_timing_totals(tmp.path()),
        Err(TrainError::Csv(CsvError::Parse { line: 2, .. }))
    ));
}
