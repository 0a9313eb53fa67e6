// marp.config.mjs: Marp CLI's settings for the decks (make slides passes it with -c).
// A line break in a source paragraph is a space, as in any Markdown: the sources are
// wrapped at 92 columns and the slide decides where lines end.
export default {
  html: false,
  options: {
    markdown: { breaks: false },
  },
};
