// The streaming update engine (gng_update) as a peripheral: its AXI4-Stream ports, irq, and an AXI4-Lite
// register file for the ARM (hw/gng_spec.toml, UPD_REG_*): CTRL (clear, irq acknowledge and enable,
// status), MAX_AGE, CYCLES, INFO. The ARM writes MAX_AGE and CTRL once per epoch and nothing per pair.
// The AXI4-Lite write handling is gng_accel's: AW and W accepted independently, each held until the
// other has arrived and the B channel is free, so either may lead and BREADY low never loses a write.
// A clear written while the engine is busy waits until it is idle (the input stream stalls meanwhile).
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_update_axil #(
    parameter N_MAX = `GNG_N_MAX,   // nodes: a power of two, 4..2**MARK_ENTRY_BITS (checked in gng_update)
    parameter DEG = `GNG_DEG_MAX    // adjacency entries per row: 2..16 (checked in gng_update)
) (
    input  wire        clk,
    input  wire        rst,
    input  wire [7:0]  s_axil_awaddr,
    input  wire        s_axil_awvalid,
    output wire        s_axil_awready,
    input  wire [31:0] s_axil_wdata,
    /* verilator lint_off UNUSEDSIGNAL */
    input  wire [3:0]  s_axil_wstrb,     // registers are written whole
    /* verilator lint_on UNUSEDSIGNAL */
    input  wire        s_axil_wvalid,
    output wire        s_axil_wready,
    output wire [1:0]  s_axil_bresp,
    output reg         s_axil_bvalid,
    input  wire        s_axil_bready,
    input  wire [7:0]  s_axil_araddr,
    input  wire        s_axil_arvalid,
    output wire        s_axil_arready,
    output reg  [31:0] s_axil_rdata,
    output wire [1:0]  s_axil_rresp,
    output reg         s_axil_rvalid,
    input  wire        s_axil_rready,
    input  wire [31:0] s_axis_tdata,
    input  wire        s_axis_tvalid,
    input  wire        s_axis_tlast,
    output wire        s_axis_tready,
    output wire [31:0] m_axis_tdata,
    output wire        m_axis_tvalid,
    output wire        m_axis_tlast,
    input  wire        m_axis_tready,
    output wire        irq
);
    localparam AW = `GNG_AGE_BITS;

    reg [AW-1:0] max_age;
    reg          clear_req, irq_ack, irq_en;
    wire         busy, pending;
    wire [31:0]  cycles;

    gng_update #(.N_MAX(N_MAX), .DEG(DEG)) u_upd (
        .clk(clk), .rst(rst), .max_age(max_age), .clear(clear_req), .irq_ack(irq_ack),
        .busy(busy), .irq(pending), .cycles(cycles),
        .s_axis_tdata(s_axis_tdata), .s_axis_tvalid(s_axis_tvalid), .s_axis_tlast(s_axis_tlast),
        .s_axis_tready(s_axis_tready),
        .m_axis_tdata(m_axis_tdata), .m_axis_tvalid(m_axis_tvalid), .m_axis_tlast(m_axis_tlast),
        .m_axis_tready(m_axis_tready));

    assign s_axil_bresp = 2'b00;
    assign s_axil_rresp = 2'b00;
    assign irq = pending && irq_en;

    // write channels (as gng_accel): the readies depend only on the holding registers, never on a valid
    reg        aw_held, w_held;
    reg [7:0]  aw_addr_r;
    reg [31:0] w_data_r;
    assign s_axil_awready = !aw_held;
    assign s_axil_wready = !w_held;
    wire       aw_have = aw_held || s_axil_awvalid;
    wire       w_have = w_held || s_axil_wvalid;
    wire       wr_fire = aw_have && w_have && (!s_axil_bvalid || s_axil_bready);
    wire [7:0] waddr = aw_held ? aw_addr_r : s_axil_awaddr;
    /* verilator lint_off UNUSEDSIGNAL */  // the registers are narrower than a word
    wire [31:0] wdata = w_held ? w_data_r : s_axil_wdata;
    /* verilator lint_on UNUSEDSIGNAL */

    always @(posedge clk) begin
        if (rst) begin
            aw_held <= 1'b0;
            w_held <= 1'b0;
            aw_addr_r <= 8'd0;
            w_data_r <= 32'd0;
        end else begin
            if (wr_fire) aw_held <= 1'b0;
            else if (s_axil_awvalid && !aw_held) begin
                aw_held <= 1'b1;
                aw_addr_r <= s_axil_awaddr;
            end
            if (wr_fire) w_held <= 1'b0;
            else if (s_axil_wvalid && !w_held) begin
                w_held <= 1'b1;
                w_data_r <= s_axil_wdata;
            end
        end
    end

    always @(posedge clk) begin
        if (rst) begin
            s_axil_bvalid <= 1'b0;
            max_age <= {AW{1'b0}};
            clear_req <= 1'b0;
            irq_ack <= 1'b0;
            irq_en <= 1'b0;
        end else begin
            irq_ack <= 1'b0;
            if (clear_req && !busy) clear_req <= 1'b0;  // the engine takes it in this cycle
            if (s_axil_bvalid && s_axil_bready) s_axil_bvalid <= 1'b0;
            if (wr_fire) begin
                s_axil_bvalid <= 1'b1;
                case (waddr)
                    `GNG_UPD_REG_CTRL: begin
                        if (wdata[`GNG_UPD_CTRL_CLEAR_BIT]) clear_req <= 1'b1;
                        irq_ack <= wdata[`GNG_UPD_CTRL_IRQ_BIT];
                        irq_en <= wdata[`GNG_UPD_CTRL_IRQ_EN_BIT];
                    end
                    `GNG_UPD_REG_MAX_AGE: max_age <= wdata[AW-1:0];
                    default: ;
                endcase
            end
        end
    end

    // read channel: single beat, ready whenever the previous response is gone or leaving this cycle
    assign s_axil_arready = !s_axil_rvalid || s_axil_rready;
    wire rd_fire = s_axil_arvalid && s_axil_arready;
    reg [31:0] rmux;
    always @* begin
        case (s_axil_araddr)
            `GNG_UPD_REG_CTRL: rmux = ({31'd0, pending} << `GNG_UPD_CTRL_IRQ_BIT)
                                    | ({31'd0, busy || clear_req} << `GNG_UPD_CTRL_BUSY_BIT)
                                    | ({31'd0, irq_en} << `GNG_UPD_CTRL_IRQ_EN_BIT);
            `GNG_UPD_REG_MAX_AGE: rmux = {{(32 - AW){1'b0}}, max_age};
            `GNG_UPD_REG_CYCLES: rmux = cycles;
            `GNG_UPD_REG_INFO: rmux = (N_MAX << `GNG_INFO_NMAX_LSB) | DEG;
            default: rmux = 32'd0;
        endcase
    end
    always @(posedge clk) begin
        if (rst) begin
            s_axil_rvalid <= 1'b0;
            s_axil_rdata <= 32'd0;
        end else begin
            if (s_axil_rvalid && s_axil_rready) s_axil_rvalid <= 1'b0;
            if (rd_fire) begin
                s_axil_rvalid <= 1'b1;
                s_axil_rdata <= rmux;
            end
        end
    end
endmodule
