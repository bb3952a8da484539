// GNG update engine, streaming (a piece of issue 10's whole loop, not yet joined to the kernel's sweep):
// (winner, second) pairs arrive on an AXI4-Stream, each becomes an UPDATE of the on-chip adjacency
// (gng_adjacency: ageing, refresh or creation of the edge, pruning, the degree limit), every node that
// lost its last edge is sent out at once as an ISO word (the slot the insertion step would reuse), and
// after the epoch's last pair (TLAST) the whole edge table goes out on the output stream, one EDGE word
// per edge (a < b, rows in slot order), closed by an END word (TLAST) with the edge count; irq then
// rises and stays up until irq_ack.
// Stream words (hw/gng_spec.toml [fields], UPD_*): in: winner [15:0], second [31:16] (the low
// log2(N_MAX) bits; a pair with winner == second is consumed and ignored); out: tag [31:30], ISO node
// [15:0], EDGE b [9:0] a [19:10] age [27:20], END edge count [15:0].
// `cycles` counts the engine's working cycles: every cycle except those spent waiting for an input word
// (idle, TVALID low) and those with an output word held by TREADY low, so it does not depend on the
// streams' pauses: a pair costs UPD_PAIR_OVERHEAD + the UPDATE + UPD_WORD_CYCLES per ISO word, the
// write-back N_MAX * (UPD_ROW_OVERHEAD + READ) + UPD_WORD_CYCLES * (edges + 1), a clear
// UPD_CLEAR_OVERHEAD + the adjacency's CLEAR.
// Reset clears the registers, not the adjacency rows (block RAM): clear first.
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_update #(
    parameter N_MAX = `GNG_N_MAX,   // nodes: a power of two, 4..2**MARK_ENTRY_BITS (checked by gng_adjacency too)
    parameter DEG = `GNG_DEG_MAX    // adjacency entries per row (the degree limit): 2..16
) (
    input  wire                     clk,
    input  wire                     rst,
    input  wire [`GNG_AGE_BITS-1:0] max_age,      // the epoch's edge age limit, held by the register file
    input  wire                     clear,        // pulse while idle: every row emptied
    input  wire                     irq_ack,      // pulse: irq low again
    output wire                     busy,         // not idle (a pair, the write-back or a clear in flight)
    output reg                      irq,
    output reg  [31:0]              cycles,       // working cycles since reset (see above)
    // AXI4-Stream in: (winner, second) pairs, TLAST on the epoch's last
    /* verilator lint_off UNUSEDSIGNAL */  // node fields wider than log2(N_MAX): the high bits are ignored
    input  wire [31:0]              s_axis_tdata,
    /* verilator lint_on UNUSEDSIGNAL */
    input  wire                     s_axis_tvalid,
    input  wire                     s_axis_tlast,
    output wire                     s_axis_tready,
    // AXI4-Stream out: ISO words during the epoch, then the edge table and END (TLAST)
    output reg  [31:0]              m_axis_tdata,
    output reg                      m_axis_tvalid,
    output reg                      m_axis_tlast,
    input  wire                     m_axis_tready
);
    localparam IW = $clog2(N_MAX);
    localparam AW = `GNG_AGE_BITS;
    localparam TASKS = DEG + 2;

    generate
        if (N_MAX < 4 || N_MAX > (1 << `GNG_MARK_ENTRY_BITS) || (N_MAX & (N_MAX - 1)) != 0) begin : g_bad_n_max
            GNG_UPD_N_MAX_must_be_a_power_of_two_from_4_to_2_pow_MARK_ENTRY_BITS bad_parameter();
        end
        if (DEG < 2 || DEG > 16) begin : g_bad_deg
            GNG_UPD_DEG_must_be_in_2_to_16 bad_parameter();
        end
    endgenerate

    localparam [3:0] S_IDLE = 4'd0, S_START = 4'd1, S_UPD = 4'd2, S_ISO = 4'd3, S_OUT_ISO = 4'd4,
                     S_RSTART = 4'd5, S_RWAIT = 4'd6, S_EDGES = 4'd7, S_OUT_EDGE = 4'd8, S_END = 4'd9,
                     S_OUT_END = 4'd10, S_CSTART = 4'd11, S_CWAIT = 4'd12;
    localparam [1:0] TAG_ISO = `GNG_UPD_TAG_ISO, TAG_EDGE = `GNG_UPD_TAG_EDGE, TAG_END = `GNG_UPD_TAG_END;

    function [31:0] tag_word(input [1:0] tag);
        tag_word = {30'd0, tag} << `GNG_UPD_TAG_LSB;
    endfunction

    reg [3:0]    state;
    reg [IW-1:0] a_r, b_r, row;
    reg          last_r;
    reg [AW-1:0] max_r;
    reg [15:0]   edges;
    reg [TASKS-1:0] iso;                    // isolated nodes of the pair still to send
    reg [TASKS*IW-1:0] iso_node;
    reg [DEG-1:0] emask;                     // entries of the row read that are edges a < b still to send

    assign s_axis_tready = (state == S_IDLE) && !clear;
    assign busy = (state != S_IDLE);
    wire take = s_axis_tvalid && s_axis_tready;
    wire held = m_axis_tvalid && !m_axis_tready;           // an output word waits for TREADY
    wire wait_in = (state == S_IDLE) && !take && !clear;   // waiting for an input word

    // ---------------------------------------------------------------- the adjacency
    wire          adj_start = (state == S_START) || (state == S_RSTART) || (state == S_CSTART);
    wire [1:0]    adj_op = (state == S_START) ? `GNG_ADJ_OP_UPDATE :
                           (state == S_RSTART) ? `GNG_ADJ_OP_READ : `GNG_ADJ_OP_CLEAR;
    wire          adj_done;
    /* verilator lint_off UNUSEDSIGNAL */  // the engine sequences on done; the adjacency's own counters unused
    wire          adj_busy;
    wire [15:0]   adj_cycles;
    /* verilator lint_on UNUSEDSIGNAL */
    wire [DEG-1:0] adj_valid;
    wire [DEG*IW-1:0] adj_nb;
    wire [DEG*AW-1:0] adj_age;
    wire [TASKS-1:0] adj_iso;
    wire [TASKS*IW-1:0] adj_iso_node;
    gng_adjacency #(.N_MAX(N_MAX), .DEG(DEG)) u_adj (
        .clk(clk), .rst(rst), .start(adj_start), .op({1'b0, adj_op}),
        .node_a((state == S_RSTART) ? row : a_r), .node_b(b_r), .node_c({IW{1'b0}}), .max_age(max_r),
        .busy(adj_busy), .done(adj_done), .cycles(adj_cycles),
        .res_valid(adj_valid), .res_nb(adj_nb), .res_age(adj_age), .res_iso(adj_iso), .res_iso_node(adj_iso_node));

    // the lowest pending ISO task and the lowest pending edge entry, one-hot, and their words (AND-OR)
    reg [TASKS-1:0] iso_oh;
    reg [DEG-1:0]   edge_oh;
    reg [IW-1:0]    iso_pick, nb_pick;
    reg [AW-1:0]    age_pick;
    integer j, k;
    always @* begin
        iso_pick = {IW{1'b0}};
        for (j = 0; j < TASKS; j = j + 1) begin
            iso_oh[j] = iso[j];
            for (k = 0; k < j; k = k + 1) iso_oh[j] = iso_oh[j] & !iso[k];
            if (iso_oh[j]) iso_pick = iso_pick | iso_node[j*IW +: IW];
        end
        nb_pick = {IW{1'b0}};
        age_pick = {AW{1'b0}};
        for (j = 0; j < DEG; j = j + 1) begin
            edge_oh[j] = emask[j];
            for (k = 0; k < j; k = k + 1) edge_oh[j] = edge_oh[j] & !emask[k];
            if (edge_oh[j]) begin
                nb_pick = nb_pick | adj_nb[j*IW +: IW];
                age_pick = age_pick | adj_age[j*AW +: AW];
            end
        end
    end

    always @(posedge clk) begin
        if (rst) begin
            state <= S_IDLE;
            irq <= 1'b0;
            cycles <= 32'd0;
            m_axis_tvalid <= 1'b0;
            m_axis_tlast <= 1'b0;
            m_axis_tdata <= 32'd0;
            a_r <= 0;
            b_r <= 0;
            row <= 0;
            last_r <= 1'b0;
            max_r <= 0;
            edges <= 16'd0;
            iso <= 0;
            iso_node <= 0;
            emask <= 0;
        end else begin
            if (irq_ack) irq <= 1'b0;
            if (!wait_in && !held) cycles <= cycles + 32'd1;
            case (state)
                S_IDLE: if (clear) state <= S_CSTART;
                else if (take) begin
                    a_r <= s_axis_tdata[IW-1:0];
                    b_r <= s_axis_tdata[`GNG_UPD_B_LSB +: IW];
                    max_r <= max_age;
                    last_r <= s_axis_tlast;
                    if (s_axis_tdata[IW-1:0] != s_axis_tdata[`GNG_UPD_B_LSB +: IW]) state <= S_START;
                    else if (s_axis_tlast) begin
                        row <= 0;
                        state <= S_RSTART;
                    end
                end
                S_START: state <= S_UPD;   // the adjacency takes the UPDATE
                S_UPD: if (adj_done) begin
                    iso <= adj_iso;
                    iso_node <= adj_iso_node;
                    state <= S_ISO;
                end
                S_ISO: if (iso == 0) begin
                    row <= 0;
                    state <= last_r ? S_RSTART : S_IDLE;
                end else begin
                    m_axis_tdata <= tag_word(TAG_ISO) | {{(32 - IW){1'b0}}, iso_pick};
                    m_axis_tvalid <= 1'b1;
                    m_axis_tlast <= 1'b0;
                    iso <= iso & ~iso_oh;
                    state <= S_OUT_ISO;
                end
                S_OUT_ISO: if (m_axis_tready) begin
                    m_axis_tvalid <= 1'b0;
                    state <= S_ISO;
                end
                S_RSTART: state <= S_RWAIT;  // the adjacency takes READ(row)
                S_RWAIT: if (adj_done) begin  // the row is in adj_* in this cycle, and stays
                    for (j = 0; j < DEG; j = j + 1)
                        emask[j] <= adj_valid[j] && adj_nb[j*IW +: IW] > row;
                    state <= S_EDGES;
                end
                S_EDGES: if (emask == 0) begin
                    row <= row + 1'b1;
                    state <= (row == {IW{1'b1}}) ? S_END : S_RSTART;
                end else begin
                    m_axis_tdata <= tag_word(TAG_EDGE) | ({{(32 - AW){1'b0}}, age_pick} << `GNG_UPD_EDGE_AGE_LSB)
                                    | ({{(32 - IW){1'b0}}, row} << `GNG_UPD_EDGE_A_LSB) | {{(32 - IW){1'b0}}, nb_pick};
                    m_axis_tvalid <= 1'b1;
                    m_axis_tlast <= 1'b0;
                    emask <= emask & ~edge_oh;
                    edges <= edges + 16'd1;
                    state <= S_OUT_EDGE;
                end
                S_OUT_EDGE: if (m_axis_tready) begin
                    m_axis_tvalid <= 1'b0;
                    state <= S_EDGES;
                end
                S_END: begin
                    m_axis_tdata <= tag_word(TAG_END) | {16'd0, edges};
                    m_axis_tvalid <= 1'b1;
                    m_axis_tlast <= 1'b1;
                    state <= S_OUT_END;
                end
                S_OUT_END: if (m_axis_tready) begin
                    m_axis_tvalid <= 1'b0;
                    m_axis_tlast <= 1'b0;
                    edges <= 16'd0;
                    irq <= 1'b1;
                    state <= S_IDLE;
                end
                S_CSTART: state <= S_CWAIT;  // the adjacency takes CLEAR
                S_CWAIT: if (adj_done) state <= S_IDLE;
                default: state <= S_IDLE;
            endcase
        end
    end
endmodule
