#[test]
fn probe() {
    for f in std::env::var("PROBE").unwrap().split(',') {
        let b = std::fs::read(f).unwrap();
        let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(&b), false);
        match &meta {
            Ok(m) => {
                for h in &m.headers {
                    println!(
                        "{f}: layer {:?} blocks {:?} chunks {} channels {:?} comp {:?}",
                        h.layer_size,
                        h.blocks,
                        h.chunk_count,
                        h.channels
                            .list
                            .iter()
                            .map(|c| (c.name.to_string(), c.sample_type, c.sampling))
                            .collect::<Vec<_>>(),
                        h.compression
                    );
                }
            }
            Err(e) => println!("{f}: meta error {e}"),
        }
        let r = goat_data::formats::exr::decode(&b, &goat_data::Limits::with_max_alloc(64 << 20));
        let st = std::fs::read_to_string("/proc/self/status").unwrap();
        let hwm = st.lines().find(|l| l.starts_with("VmHWM")).unwrap();
        println!("{f}: {:?} {hwm}", r.map(|m| (m.width(), m.height())));
        std::fs::write("/proc/self/clear_refs", "5").unwrap();
    }
}
