"""``splice_doc``: the generated stage reference replaces the section between the markers, or is appended."""

from gustcli.stages.catalog import DOC_BEGIN, DOC_END, splice_doc

SECTION = f"{DOC_BEGIN}\nnew reference\n{DOC_END}\n"


def test_section_between_the_markers_is_replaced_and_the_rest_kept():
    text = f"# Stage API\n\nintro\n\n{DOC_BEGIN}\nold reference\n{DOC_END}\n\n## After\n"
    assert splice_doc(text, SECTION) == f"# Stage API\n\nintro\n\n{DOC_BEGIN}\nnew reference\n{DOC_END}\n\n## After\n"


def test_without_both_markers_the_section_is_appended_after_one_blank_line():
    assert splice_doc("# Stage API\n\nintro\n\n\n", SECTION) == "# Stage API\n\nintro\n\n" + SECTION
    # one marker alone is no section to replace (a hand edit lost the other): append, keep the text as it was
    only_end = f"intro\n{DOC_END}\n"
    assert splice_doc(only_end, SECTION) == f"intro\n{DOC_END}\n\n" + SECTION
    only_begin = f"intro\n{DOC_BEGIN}\n"
    assert splice_doc(only_begin, SECTION) == f"intro\n{DOC_BEGIN}\n\n" + SECTION
