"""grader.marchcalls: lab 2's check, on made-up disassembly and on the stages' binaries."""

from __future__ import annotations

from grader.marchcalls import calls_in_march

HEAD = "0000000000001000 <{name}>:\n"


def dump(**functions: list[str]) -> str:
    out = []
    for name, lines in functions.items():
        out.append(HEAD.format(name=name))
        out += [f"    1{i:03x}:\t{line}\n" for i, line in enumerate(lines)]
        out.append("\n")
    return "".join(out)


def test_a_march_that_calls_only_its_search_and_the_c_library_is_clean() -> None:
    text = dump(march_primary=["call   2000 <nearest_on_ray>", "ret"],
                march_shadow=["call   2100 <object_rays_set_dir>",
                              "call   2000 <nearest_on_ray>"],
                nearest_on_ray=["call   21e0 <sqrtf@plt>", "call   2000 <nearest_on_ray>",
                                "notrack jmp *%rax", "ret"],
                object_rays_set_dir=["ret"])
    assert calls_in_march(text, set()) == []


def test_an_indirect_call_and_a_helper_left_out_of_line_are_counted() -> None:
    text = dump(march_primary=["call   3e00 <v3_madd>", "call   2db0 <scene_distance>"],
                march_shadow=["call   2db0 <scene_distance>"],
                scene_distance=["call   *(%rax)", "call   3e70 <v3_length>",
                                "jmp    3e80 <box_distance>"],
                v3_madd=["ret"], v3_length=["ret"], box_distance=["ret"])
    left = calls_in_march(text, set())
    assert len(left) == 3
    assert left[0].startswith("scene_distance: call   *(%rax)")
    assert any("v3_length" in c for c in left) and any("box_distance" in c for c in left)


def test_calls_into_common_are_the_grader_s_own_code() -> None:
    text = dump(march_primary=["call   2000 <search>"], march_shadow=["ret"],
                search=["call   3000 <mat3_rotation_deg>"], mat3_rotation_deg=["ret"])
    assert calls_in_march(text, {"mat3_rotation_deg"}) == []
    assert len(calls_in_march(text, set())) == 1


def test_a_march_without_its_entry_points_is_a_problem() -> None:
    left = calls_in_march(dump(render=["ret"]), set())
    assert len(left) == 1 and "march_primary" in left[0] and "not found" in left[0]
