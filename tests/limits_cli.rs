//! Issue "Nothing unbounded", the CLI's part: every file it reads has a size limit (also a
//! FIFO or a device, which report no size), a parameter file names each parameter once, a
//! measured spectrum may start with a UTF-8 byte-order mark, and a refused argument leaves
//! stdout empty. The reproducers of the issue, as tests.

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn cli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fractional-isolator")).args(args).stdin(Stdio::null()).output().expect("the CLI runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("limits_cli");
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn an_endless_device_is_refused_at_its_limit_not_read_whole() {
    // measured before: `spectrum --params /dev/zero` grew to 21.6 GB RSS in 31 s
    let t = Instant::now();
    let o = cli(&["spectrum", "--params", "/dev/zero"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("/dev/zero has more than 1048576 bytes"), "{}", stderr(&o));
    assert!(o.stdout.is_empty());
    let o = cli(&["fit", "/dev/zero"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("measured spectrum /dev/zero has more than 67108864 bytes"), "{}", stderr(&o));
    // reading 64 MiB and refusing takes well under a second; 10 s is a hang
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
}

#[test]
fn a_large_regular_file_is_refused_by_its_size_before_reading() {
    let f = tmp("big.json");
    let file = std::fs::File::create(&f).unwrap();
    file.set_len(2 << 20).unwrap(); // sparse: 2 MiB of zeros
    let o = cli(&["spectrum", "--params", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains(&format!("{} has 2097152 bytes: at most 1048576 bytes are read", f.display())), "{}", stderr(&o));
}

#[test]
fn a_fifo_is_read_with_the_same_limit() {
    let f = tmp("fifo");
    let _ = std::fs::remove_file(&f);
    assert!(Command::new("mkfifo").arg(&f).status().unwrap().success(), "mkfifo (coreutils) is needed");
    let path = f.clone();
    let writer = std::thread::spawn(move || {
        use std::io::Write;
        let mut w = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        let block = vec![b' '; 1 << 16];
        // until the reader closes its end (broken pipe)
        while w.write_all(&block).is_ok() {}
    });
    let o = cli(&["spectrum", "--params", f.to_str().unwrap()]);
    writer.join().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("has more than 1048576 bytes"), "{}", stderr(&o));
}

#[test]
fn a_parameter_given_twice_is_refused() {
    let f = tmp("dup.json");
    std::fs::write(&f, r#"{"m": 0.44, "m": 5}"#).unwrap();
    let o = cli(&["spectrum", "--params", f.to_str().unwrap(), "--freqs", "1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("\"m\" is given twice"), "{}", stderr(&o));
    assert!(o.stdout.is_empty());
}

#[test]
fn a_csv_with_a_utf8_byte_order_mark_is_read() {
    let o = cli(&["spectrum", "--for-fit", "--f-lo", "10", "--f-hi", "300", "--n", "12"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut bom = b"\xef\xbb\xbf".to_vec();
    bom.extend(&o.stdout);
    let f = tmp("bom.csv");
    std::fs::write(&f, &bom).unwrap();
    let fit = cli(&["fit", f.to_str().unwrap()]);
    assert!(fit.status.success(), "{}", stderr(&fit));
    assert!(String::from_utf8_lossy(&fit.stdout).contains("\"params\""));
}

#[test]
fn a_refused_frequency_writes_nothing_to_stdout() {
    // measured before: the CSV header, then exit 2
    for f in ["1e400", "-1", "nan"] {
        let o = cli(&["spectrum", "--freqs", &format!("1,{f}")]);
        assert_eq!(o.status.code(), Some(2), "{f}: {}", stderr(&o));
        assert!(o.stdout.is_empty(), "{f}: {}", String::from_utf8_lossy(&o.stdout));
    }
}
