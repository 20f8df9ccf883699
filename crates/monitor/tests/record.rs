//! A record's numbers come back as the very doubles that were written (shortest round-trip
//! text, parsed correctly rounded), which the replay equality rests on.

use rampguard_monitor::{Line, Parser, Scalar};

#[test]
fn seventeen_digit_numbers_parse_to_the_written_double() {
    // values whose shortest text has 17 digits: a fast parser can land 1 ulp off
    let hard = [
        201.978_260_869_565_22,
        0.1 + 0.2,
        2.245_433_169_989_859_8,
        1.039_093_865_376_141e-15,
        5e-324,
        f64::MAX,
        -0.0,
    ];
    let channels = vec!["flow_1000m".to_string()];
    let mut p = Parser::new(&channels, 3);
    for x in hard {
        let text = format!(
            "{{\"t\":{x:?},\"sigma\":2,\"u_nominal\":{x:?},\"q_s\":{x:?},\"flow_1000m\":{x:?}}}"
        );
        assert_eq!(p.parse(&text), Ok(Line::Record), "{text}");
        let r = p.record();
        for v in [r.t, r.u_nominal, r.q_s, r.readings[0].unwrap()] {
            assert_eq!(v.to_bits(), x.to_bits(), "{text}");
        }
    }
}

#[test]
fn scalars_are_classified_by_their_text() {
    assert_eq!(Scalar::of_json("null"), Scalar::Null);
    assert_eq!(Scalar::of_json(" 3 "), Scalar::Number(3.0));
    assert_eq!(Scalar::of_json("-2.5e-3"), Scalar::Number(-2.5e-3));
    assert_eq!(Scalar::of_json("true"), Scalar::Other("a boolean"));
    assert_eq!(Scalar::of_json("\"3\""), Scalar::Other("a string"));
    assert_eq!(Scalar::of_json("[1]"), Scalar::Other("an array"));
    assert_eq!(Scalar::of_json("{}"), Scalar::Other("an object"));
    assert_eq!(Scalar::of_json("1e999"), Scalar::Number(f64::INFINITY));
}
