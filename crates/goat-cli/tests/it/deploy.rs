//! The deployment files in `deploy/` are valid: the Kubernetes manifest against the Kubernetes
//! OpenAPI schemas (kubernetes-validate, installed into target/pydeps by tools/test.sh), strict
//! (no unknown fields); a copy with a misspelt field must fail, so the check can fail.

use crate::common;

use common::{python, python_with, repo};

fn validate(file: &std::path::Path) -> std::process::Output {
    python()
        .args(["-m", "kubernetes_validate", "--strict", "-k", "1.33.0"])
        .arg(file)
        .output()
        .expect("python3 runs")
}

#[test]
fn the_kubernetes_manifest_is_valid_and_the_check_can_fail() {
    if python_with("kubernetes_validate").is_none() {
        return;
    }
    for name in ["goat-shards.yaml", "goat-shards-merge.yaml"] {
        let o = validate(&repo().join("deploy/kubernetes").join(name));
        let text =
            String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{text}");
        assert_eq!(
            text.matches("passed for resource job/").count(),
            1,
            "{text}"
        );
    }
    let manifest = repo().join("deploy/kubernetes/goat-shards.yaml");
    let t = tempfile::tempdir().unwrap();
    let bad = t.path().join("bad.yaml");
    let yaml = std::fs::read_to_string(&manifest).unwrap();
    std::fs::write(&bad, yaml.replace("  parallelism: 16", "  parallelsm: 16")).unwrap();
    let o = validate(&bad);
    assert!(!o.status.success(), "a misspelt field passed");
}
