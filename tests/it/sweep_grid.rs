//! Multirun grid expansion (Hydra's basic sweeper): cartesian order with the
//! last override varying fastest, `range()` as Python's, commas inside quotes
//! and brackets kept.

use hammerlab::sweep::expand::{expand, expand_override};

fn strs(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

#[test]
fn cartesian_order_last_fastest() {
    let jobs = expand(&strs(&["agent.num_critics=2,10", "utd=1,5", "seed=1"])).unwrap();
    let want: Vec<Vec<String>> = vec![
        strs(&["agent.num_critics=2", "utd=1", "seed=1"]),
        strs(&["agent.num_critics=2", "utd=5", "seed=1"]),
        strs(&["agent.num_critics=10", "utd=1", "seed=1"]),
        strs(&["agent.num_critics=10", "utd=5", "seed=1"]),
    ];
    assert_eq!(jobs, want);
    assert_eq!(expand(&[]).unwrap(), vec![Vec::<String>::new()]);
    assert_eq!(expand(&strs(&["a=1,2", "b=1,2,3", "c=x,y"])).unwrap().len(), 12);
}

#[test]
fn ranges_end_exclusive_with_step() {
    assert_eq!(expand_override("seed=range(1,4)").unwrap(), strs(&["seed=1", "seed=2", "seed=3"]));
    assert_eq!(
        expand_override("seed=range(0,10,2)").unwrap(),
        strs(&["seed=0", "seed=2", "seed=4", "seed=6", "seed=8"])
    );
    assert_eq!(expand_override("seed=range(3)").unwrap(), strs(&["seed=0", "seed=1", "seed=2"]));
    // A range and plain values in one list.
    assert_eq!(expand_override("seed=range(1,3),7").unwrap(), strs(&["seed=1", "seed=2", "seed=7"]));
    for bad in ["seed=range(4,1)", "seed=range(1,4,0)", "seed=range(a,4)", "seed=range(1,2,3,4)"] {
        let e = expand_override(bad).unwrap_err();
        assert!(e.message.contains("range"), "{bad}: {e}");
    }
}

#[test]
fn commas_in_quotes_and_brackets_do_not_split() {
    assert_eq!(expand_override("name='a,b'").unwrap(), strs(&["name='a,b'"]));
    assert_eq!(expand_override("name='a,b',\"c,d\",e").unwrap(), strs(&["name='a,b'", "name=\"c,d\"", "name=e"]));
    assert_eq!(expand_override("env.hand_init=[0,0.4,0.2]").unwrap(), strs(&["env.hand_init=[0,0.4,0.2]"]));
    assert_eq!(
        expand_override("env.hand_init=[0,0.4,0.2],[0,0.6,0.2]").unwrap(),
        strs(&["env.hand_init=[0,0.4,0.2]", "env.hand_init=[0,0.6,0.2]"])
    );
    assert_eq!(expand_override("m={a: 1, b: 2}").unwrap(), strs(&["m={a: 1, b: 2}"]));
    // Prefixes and deletions pass through.
    assert_eq!(expand_override("+note=x,y").unwrap(), strs(&["+note=x", "+note=y"]));
    assert_eq!(expand_override("~horizon").unwrap(), strs(&["~horizon"]));
    for bad in ["x=[1,2", "x='a,b", "x=1,,2", "x=1,", "x=1]"] {
        assert!(expand_override(bad).is_err(), "{bad}");
    }
}
